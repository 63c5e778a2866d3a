"""Scripted viewers, for piloting an A/B test before people see it (and for its tests): the server
started as its real command on a free local port, viewers that vote through the real page in
headless Chromium (selenium with Debian's chromium and chromium-driver; no browser download), and
plain HTTP viewers for load. Every viewer prefers a planted system with a set probability, from
its own seed, so a panel's outcome is known in advance.

Traffic goes to 127.0.0.1 only; every loop is bounded in count and time."""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMEDRIVER = ("/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver")


def fresh_database(out: str | os.PathLike) -> Path:
    """``<out>/votes.sqlite`` with no votes: the directory made, an earlier run's database and its
    WAL files removed (a pilot or benchmark starts from nothing)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "votes.sqlite"
    for f in (db, db.with_suffix(".sqlite-wal"), db.with_suffix(".sqlite-shm")):
        f.unlink(missing_ok=True)
    return db


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python -m vsynth.bin.abtest_serve`` on 127.0.0.1:<free port>, until ``stop`` (or the ``with``
    block ends). ``args`` are its options; its output goes to ``log``."""

    def __init__(
        self,
        definition: str | os.PathLike,
        db: str | os.PathLike,
        args: list[str] = (),
        log: str | os.PathLike | None = None,
        port: int | None = None,
    ):
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.cmd = [
            sys.executable,
            "-m",
            "vsynth.bin.abtest_serve",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--db",
            str(db),
            *args,
            str(definition),
        ]
        self.log = Path(log) if log else Path(db).with_suffix(".server.log")
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 60) -> "Server":
        self.log.parent.mkdir(parents=True, exist_ok=True)
        out = open(self.log, "a")
        self.proc = subprocess.Popen(self.cmd, stdout=out, stderr=subprocess.STDOUT)
        out.close()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"the A/B test server exited with {self.proc.returncode}: {self.log.read_text()[-2000:]}"
                )
            try:
                with urllib.request.urlopen(self.url + "/", timeout=2):
                    return self
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the A/B test server did not answer on {self.url} within {timeout} s")

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def __enter__(self) -> "Server":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def browser_available() -> str | None:
    """Why headless Chromium cannot run here (None where it can)."""
    if not any(Path(p).is_file() for p in CHROMIUM):
        return "Debian's chromium is not installed (utils/setup_browser.sh installs it)"
    if not any(Path(p).is_file() for p in CHROMEDRIVER):
        return "Debian's chromium-driver is not installed (utils/setup_browser.sh installs it)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (requirements.txt)"
    return None


def chromium(width: int = 1100, height: int = 900):
    """A headless Chromium under selenium, from the system's binary and driver."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = next(p for p in CHROMIUM if Path(p).is_file())
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--mute-audio",
        "--autoplay-policy=no-user-gesture-required",
        f"--window-size={width},{height}",
    ):
        opts.add_argument(a)
    service = Service(executable_path=next(p for p in CHROMEDRIVER if Path(p).is_file()))
    driver = webdriver.Chrome(options=opts, service=service)
    driver.set_page_load_timeout(60)
    return driver


@dataclass
class Preference:
    """A scripted viewer's taste: ``system`` chosen with probability ``p`` in its pairs; the real
    recording always wins an attention check (``attentive``) or is ignored."""

    system: str
    p: float = 0.8
    attentive: bool = True


def choose(pref: Preference, left: str, right: str, rng: random.Random, reference: str = "reference") -> str:
    if reference in (left, right):
        real = "left" if left == reference else "right"
        return real if pref.attentive else ("right" if real == "left" else "left")
    if pref.system not in (left, right):
        return rng.choice(["left", "right"])
    wins = rng.random() < pref.p
    on_left = left == pref.system
    return "left" if wins == on_left else "right"


def browser_viewer(
    driver,
    url: str,
    systems_of: dict[str, str],
    pref: Preference,
    seed: int,
    max_trials: int = 100,
    timeout: float = 60,
    screenshots: Path | None = None,
    drifts: list | None = None,
    keywords: dict[str, dict] | None = None,
    think: tuple[float, float] = (0.0, 0.0),
) -> int:
    """One viewer through the real page of any mode: start, then for each trial press Play, wait
    until the answers open (the server saw the play-through), answer (A/B: by ``pref``; MOS: 5 for
    ``pref.system`` and the real recording, 2 or 3 for the others; intelligibility: the sentence's
    ``keywords`` where given; each after ``think`` seconds drawn uniformly), until the thanks page.
    ``systems_of`` maps a video's SHA-256 to its system (the viewer's script reads the page's video
    URLs; the page does not say which is which). Returns the number of votes cast; ``drifts`` gets,
    per pair, the largest offset in seconds between the two videos while both played (None where
    none was sampled)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    rng = random.Random(seed)
    drifts = [] if drifts is None else drifts
    wait = WebDriverWait(driver, timeout)
    driver.delete_all_cookies()
    driver.get(url + "/")
    if screenshots:
        driver.save_screenshot(str(screenshots / "start.png"))
    driver.find_element(By.ID, "start").click()
    votes = 0
    for _ in range(max_trials):
        wait.until(lambda d: d.find_elements(By.ID, "done") or d.find_elements(By.ID, "pair"))
        if driver.find_elements(By.ID, "done"):
            return votes
        pair = driver.find_element(By.ID, "pair")
        position = pair.get_attribute("data-position")
        mode = pair.get_attribute("data-mode")
        ids = ("left", "right") if mode == "ab" else ("left",)
        sha = [driver.find_element(By.ID, s).get_attribute("src").rsplit("/", 1)[1][:64] for s in ids]
        shown = [systems_of[x] for x in sha]
        play = wait.until(EC.element_to_be_clickable((By.ID, "play")))
        play.click()
        first = {"ab": "vote-left", "mos": "rate-5", "intelligibility": "letter-A"}[mode]
        wait.until(EC.element_to_be_clickable((By.ID, first)))
        sync = driver.execute_script("return window.vsynthSync")
        drifts.append(sync["maxDrift"] if sync and sync["samples"] else None)
        if screenshots and votes == 0:
            driver.save_screenshot(str(screenshots / "pair.png"))
        time.sleep(rng.uniform(*think))  # a person's pause before answering
        if mode == "ab":
            driver.find_element(By.ID, f"vote-{choose(pref, shown[0], shown[1], rng)}").click()
        elif mode == "mos":
            top = shown[0] in (pref.system, "reference")
            driver.find_element(By.ID, f"rate-{5 if top else rng.choice([2, 3])}").click()
        else:
            kw = (keywords or {}).get(pair.get_attribute("data-utt")) or {"letter": "a", "digit": "0"}
            driver.find_element(By.ID, f"letter-{kw['letter'].upper()}").click()
            digit = wait.until(EC.element_to_be_clickable((By.ID, f"digit-{kw['digit']}")))
            if screenshots and votes == 0:
                driver.save_screenshot(str(screenshots / "digit.png"))
            digit.click()
        votes += 1
        # the next page: another pair or the thanks page
        wait.until(
            lambda d: (
                d.find_elements(By.ID, "done")
                or d.find_elements(By.CSS_SELECTOR, f"#pair:not([data-position='{position}'])")
            )
        )
    raise RuntimeError(f"viewer {seed}: no thanks page after {max_trials} pairs")


class HttpViewer:
    """A viewer as a plain HTTP client (its own cookies), doing what the page's script does: the
    start page (its CSRF cookie), start, then for each trial report the start of playback, wait
    the stimulus's duration, report its end, and answer. ``source`` binds the client to a local
    address (127.0.0.2, ...: another client to the server's per-client limits)."""

    def __init__(self, url: str, timeout: float = 30, source: str | None = None):
        self.url = url
        self.timeout = timeout
        self.source = source
        self.cookies: dict[str, str] = {}

    def request(
        self, path: str, body: bytes | None = None, headers: dict | None = None, method: str | None = None
    ) -> tuple[int, bytes]:
        """One request (redirects followed, as a browser would: a 303 becomes a GET)."""
        import http.client
        from urllib.parse import urlsplit

        method = method or ("POST" if body is not None else "GET")
        for _ in range(5):
            u = urlsplit(self.url)
            c = http.client.HTTPConnection(
                u.hostname, u.port, timeout=self.timeout, source_address=(self.source, 0) if self.source else None
            )
            h = dict(headers or {})
            if self.cookies:
                h["Cookie"] = "; ".join(f"{k}={v}" for k, v in self.cookies.items())
            try:
                c.request(method, path, body=body, headers=h)
                r = c.getresponse()
                data = r.read()
            finally:
                c.close()
            for line in r.headers.get_all("Set-Cookie") or []:
                name, _, rest = line.partition("=")
                self.cookies[name.strip()] = rest.split(";", 1)[0]
            if r.status in (301, 302, 303) and r.headers.get("Location"):
                path, body, method, headers = r.headers["Location"], None, "GET", {}
                continue
            return r.status, data
        raise RuntimeError(f"{self.url}{path}: too many redirects")

    @property
    def csrf(self) -> str:
        return self.cookies.get("vsynth_csrf", "")

    def start(self) -> None:
        status, _ = self.request("/")
        if status != 200:
            raise RuntimeError(f"start page: status {status}")
        status, body = self.request(
            "/start", f"csrf={self.csrf}".encode(), {"Content-Type": "application/x-www-form-urlencoded"}, "POST"
        )
        if status != 200:  # the redirect to /trial is followed
            raise RuntimeError(f"start: status {status}: {body[:200]!r}")

    def post_json(self, path: str, obj) -> tuple[int, dict]:
        body = json.dumps(obj).encode()
        status, out = self.request(path, body, {"Content-Type": "application/json", "X-CSRF-Token": self.csrf})
        try:
            return status, json.loads(out or b"{}")
        except ValueError:
            return status, {"error": out[:200].decode(errors="replace")}

    def next(self) -> dict:
        status, body = self.request("/api/next")
        if status != 200:
            raise RuntimeError(f"next: status {status}: {body[:200]!r}")
        return json.loads(body)

    def played(self, position: int, event: str) -> tuple[int, dict]:
        return self.post_json("/api/played", {"position": position, "event": event})

    def watch(self, trial: dict, speed: float = 1.0) -> None:
        """Report a play-through of a trial, taking its duration (over ``speed``) to do so."""
        status, out = self.played(trial["position"], "start")
        if status != 200:
            raise RuntimeError(f"play start of trial {trial['position']}: status {status} {out}")
        time.sleep((trial.get("duration") or 0) / speed)
        status, out = self.played(trial["position"], "end")
        if status != 200:
            raise RuntimeError(f"play end of trial {trial['position']}: status {status} {out}")

    def vote(self, position: int, choice: str | None = None, plays: int = 1, **answer) -> tuple[int, dict]:
        body = {"position": position, **answer}
        if choice is not None:
            body["choice"] = choice
        return self.post_json("/api/vote", body)


def http_panel_viewer(
    url: str,
    systems_of: dict[str, str],
    pref: Preference,
    seed: int,
    max_trials: int = 100,
    watch: bool = True,
    source: str | None = None,
    think: tuple[float, float] = (0.0, 0.0),
) -> list[tuple[int, str]]:
    """One HTTP viewer of an A/B test voting every pair (each played through first, where
    ``watch``, then ``think`` seconds, drawn uniformly, before answering); returns the (position,
    choice) of each vote it cast, and raises on any status but 200."""
    rng = random.Random(seed)
    v = HttpViewer(url, source=source)
    v.start()
    cast = []
    for _ in range(max_trials):
        n = v.next()
        t = n["trial"]
        if t is None:
            return cast
        if watch:
            v.watch(t)
        time.sleep(rng.uniform(*think))
        left = systems_of[t["left"].rsplit("/", 1)[1][:64]]
        right = systems_of[t["right"].rsplit("/", 1)[1][:64]]
        choice = choose(pref, left, right, rng)
        status, out = v.vote(t["position"], choice)
        if status != 200:
            raise RuntimeError(f"viewer {seed}: vote on pair {t['position']}: status {status} {out}")
        cast.append((t["position"], choice))
    raise RuntimeError(f"viewer {seed}: still voting after {max_trials} pairs")


def slow_client(url: str, source: str | None, interval: float, until: float, record: list) -> None:
    """A slowloris client: a request line, then a header line every ``interval`` seconds, never
    finishing, until the server closes the connection or ``until`` (time.monotonic()) passes;
    appends to ``record`` how long the connection lasted (None where it was refused at once)."""
    from urllib.parse import urlsplit

    u = urlsplit(url)
    began = time.monotonic()
    try:
        s = socket.create_connection((u.hostname, u.port), timeout=5, source_address=(source, 0) if source else None)
    except OSError:
        record.append(None)
        return
    try:
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
        s.settimeout(interval)
        while time.monotonic() < until:
            try:
                if s.recv(1) == b"":
                    break  # closed by the server
            except socket.timeout:
                pass
            except OSError:
                break
            try:
                s.sendall(b"X-Slow: 1\r\n")
            except OSError:
                break
        record.append(time.monotonic() - began)
    finally:
        s.close()


class KeepAliveBrowser:
    """What a browser does to the server, without the browser: two HTTP/1.1 keep-alive connections
    (Chromium held two for 125 s or more per viewer), the start page and a video fetched over them,
    then both held open and idle until ``close``."""

    def __init__(self, url: str, video_path: str, source: str | None = None, timeout: float = 30):
        import http.client
        from urllib.parse import urlsplit

        u = urlsplit(url)
        sa = (source, 0) if source else None
        self.conns = [http.client.HTTPConnection(u.hostname, u.port, timeout=timeout, source_address=sa) for _ in "ab"]
        self.statuses = []
        for c, path in zip(self.conns, ("/", video_path)):
            c.request("GET", path, headers={"Connection": "keep-alive"})
            r = c.getresponse()
            r.read()
            self.statuses.append(r.status)

    def alive(self) -> int:
        """How many of its connections the server still holds open."""
        n = 0
        for c in self.conns:
            sock = c.sock
            if sock is None:
                continue
            sock.setblocking(False)
            try:
                n += sock.recv(1, socket.MSG_PEEK) != b""
            except BlockingIOError:
                n += 1
            except OSError:
                pass
            finally:
                sock.setblocking(True)
        return n

    def close(self) -> None:
        for c in self.conns:
            c.close()


def systems_by_hash(definition) -> dict[str, str]:
    """SHA-256 -> system (or reference) name, from a loaded definition."""
    out = {}
    for s in definition.sentences:
        for k, v in s.videos.items():
            out[v.sha256] = k
    return out

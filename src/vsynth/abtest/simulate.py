"""Scripted viewers, for piloting an A/B test before people see it (and for its tests): the server
started as its real command on a free local port, viewers that vote through the real page in
headless Chromium (selenium with Debian's chromium and chromium-driver; no browser download), and
plain HTTP viewers for load. Every viewer prefers a planted system with a set probability, from
its own seed, so a panel's outcome is known in advance.

Traffic goes to 127.0.0.1 only; every loop is bounded in count and time."""

from __future__ import annotations

import http.cookiejar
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
) -> int:
    """One viewer through the real page: start, then for each pair press Play, wait until the
    answers open (the pair has played through), answer, until the thanks page. ``systems_of`` maps a
    video's SHA-256 to its system (the viewer's script reads the page's video URLs; the page does not
    say which is which). Returns the number of votes cast; ``drifts`` gets, per pair, the largest
    offset in seconds between the two videos while both played (None where none was sampled)."""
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
        sha = [driver.find_element(By.ID, s).get_attribute("src").rsplit("/", 1)[1][:64] for s in ("left", "right")]
        left, right = systems_of[sha[0]], systems_of[sha[1]]
        play = wait.until(EC.element_to_be_clickable((By.ID, "play")))
        play.click()
        wait.until(EC.element_to_be_clickable((By.ID, "vote-left")))
        sync = driver.execute_script("return window.vsynthSync")
        drifts.append(sync["maxDrift"] if sync and sync["samples"] else None)
        if screenshots and votes == 0:
            driver.save_screenshot(str(screenshots / "pair.png"))
        choice = choose(pref, left, right, rng)
        driver.find_element(By.ID, f"vote-{choice}").click()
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
    """A viewer as a plain HTTP client (its own cookie jar): start, then fetch the next pair and
    vote, as the page's script does."""

    def __init__(self, url: str, timeout: float = 30):
        self.url = url
        self.jar = http.cookiejar.CookieJar()
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(self.jar))
        self.timeout = timeout

    def request(
        self, path: str, body: bytes | None = None, headers: dict | None = None, method: str | None = None
    ) -> tuple[int, bytes]:
        req = urllib.request.Request(self.url + path, data=body, headers=headers or {}, method=method)
        try:
            with self.opener.open(req, timeout=self.timeout) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    def start(self) -> None:
        status, _ = self.request("/start", b"", method="POST")
        if status != 200:  # the redirect to /trial is followed
            raise RuntimeError(f"start: status {status}")

    def next(self) -> dict:
        status, body = self.request("/api/next")
        if status != 200:
            raise RuntimeError(f"next: status {status}: {body[:200]!r}")
        return json.loads(body)

    def vote(self, position: int, choice: str, plays: int = 1) -> tuple[int, dict]:
        body = json.dumps({"position": position, "choice": choice, "plays": plays}).encode()
        status, out = self.request("/api/vote", body, {"Content-Type": "application/json"})
        return status, json.loads(out or b"{}")


def http_panel_viewer(
    url: str, systems_of: dict[str, str], pref: Preference, seed: int, max_trials: int = 100
) -> list[tuple[int, str]]:
    """One HTTP viewer voting every pair; returns the (position, choice) of each vote it cast, and
    raises on any status but 200."""
    rng = random.Random(seed)
    v = HttpViewer(url)
    v.start()
    cast = []
    for _ in range(max_trials):
        n = v.next()
        t = n["trial"]
        if t is None:
            return cast
        left = systems_of[t["left"].rsplit("/", 1)[1][:64]]
        right = systems_of[t["right"].rsplit("/", 1)[1][:64]]
        choice = choose(pref, left, right, rng)
        status, out = v.vote(t["position"], choice)
        if status != 200:
            raise RuntimeError(f"viewer {seed}: vote on pair {t['position']}: status {status} {out}")
        cast.append((t["position"], choice))
    raise RuntimeError(f"viewer {seed}: still voting after {max_trials} pairs")


def systems_by_hash(definition) -> dict[str, str]:
    """SHA-256 -> system (or reference) name, from a loaded definition."""
    out = {}
    for s in definition.sentences:
        for k, v in s.videos.items():
            out[v.sha256] = k
    return out

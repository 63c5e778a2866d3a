"""The A/B test (stage 14 and vsynth.abtest): the analysis against hand-computed figures, balanced and
reproducible assignments, and the real server (its own command, on a free local port, started and
stopped here): the rules of its votes, bad input and forged ids refused with nothing stored, votes
that survive a restart, 50 concurrent viewers, and a viewer voting through the real page in
headless Chromium."""

from __future__ import annotations

import http.client
import json
import shutil
import sqlite3
import subprocess
import sys
import threading
from datetime import datetime
from pathlib import Path

import pytest
from conftest import make_video
from scipy.stats import beta

from vsynth.abtest import analysis, definition, quality
from vsynth.abtest.assign import assign, viewer_seed
from vsynth.abtest.simulate import (
    HttpViewer,
    Preference,
    Server,
    browser_viewer,
    http_panel_viewer,
    systems_by_hash,
)
from vsynth.abtest.store import Store


def _row(viewer, position, a, b, chosen, kind="test", utt=None):
    left, right = (a, b) if position % 2 == 0 else (b, a)
    choice = "none" if chosen is None else ("left" if chosen == left else "right")
    return {
        "viewer": viewer,
        "position": position,
        "kind": kind,
        "utt": utt or f"u{position}",
        "left_system": left,
        "right_system": right,
        "choice": choice,
        "chosen": chosen,
    }


def test_analysis_matches_hand_computed_majority_wins_and_binomial():
    rows = [
        # viewer 1: DNN twice, HMM once -> prefers DNN
        _row(1, 0, "DNN", "HMM", "DNN"),
        _row(1, 1, "DNN", "HMM", "DNN"),
        _row(1, 2, "DNN", "HMM", "HMM"),
        # viewer 2: HMM twice -> prefers HMM; one "no preference"
        _row(2, 0, "DNN", "HMM", "HMM"),
        _row(2, 1, "DNN", "HMM", "HMM"),
        _row(2, 2, "DNN", "HMM", "DNN"),
        _row(2, 3, "DNN", "HMM", None),
        # viewer 3: DNN three times
        _row(3, 0, "DNN", "HMM", "DNN"),
        _row(3, 1, "DNN", "HMM", "DNN"),
        _row(3, 2, "DNN", "HMM", "DNN"),
        # viewer 4 fails the attention check (chose the synthesis over the real video): left out
        _row(4, 0, "reference", "DNN", "DNN", kind="attention"),
        _row(4, 1, "DNN", "HMM", "HMM"),
        # viewer 5 passes it
        _row(5, 0, "reference", "HMM", "reference", kind="attention"),
        _row(5, 1, "DNN", "HMM", "HMM"),
        _row(5, 2, "DNN", "HMM", "HMM"),
    ]
    r = analysis.analyse(rows, [("DNN", "HMM")])
    assert r["attention"] == {"viewers_checked": 2, "checks": 2, "passed": 1, "viewers_failed": ["4"], "excluded": True}
    p = r["pairs"][0]
    assert {v: c["majority"] for v, c in p["per_viewer"].items()} == {"1": "DNN", "2": "HMM", "3": "DNN", "5": "HMM"}
    assert p["viewers"]["DNN"] == 2 and p["viewers"]["HMM"] == 2 and p["viewers"]["tie"] == 0
    assert p["viewers"]["share_a"] == 0.5
    # sign test of 2 of 4 viewers: p = 1
    assert p["viewers"]["test"]["p"] == pytest.approx(1.0)
    # pooled: DNN 6 of 11 decided votes (1 no preference); p = 2 * P(X <= 5 | 11, 1/2) = 2 * 1024 / 2048 = 1
    q = p["pooled"]
    assert (q["k"], q["n"], p["no_preference"]) == (6, 11, 1)
    assert q["p"] == pytest.approx(1.0)
    # Clopper-Pearson by its beta-quantile formula
    assert q["ci95"][0] == pytest.approx(beta.ppf(0.025, 6, 6)) and q["ci95"][1] == pytest.approx(beta.ppf(0.975, 7, 5))
    assert p["per_sentence"]["u0"] == {"DNN": 2, "HMM": 1, "none": 0}
    # hand-computed two-sided p-values: 9 of 10 -> 2 * 11 / 1024; 6 of 9 -> 2 * 130 / 512
    assert analysis.binomial(9, 10)["p"] == pytest.approx(22 / 1024)
    assert analysis.binomial(6, 9)["p"] == pytest.approx(260 / 512)
    assert analysis.binomial(12, 15)["p"] == pytest.approx(2 * (455 + 105 + 15 + 1) / 2**15)
    # keeping the failed viewer
    kept = analysis.analyse(rows, [("DNN", "HMM")], exclude_failed=False)["pairs"][0]
    assert kept["pooled"]["n"] == 12 and kept["per_viewer"]["4"]["majority"] == "HMM"
    md = analysis.markdown(r, "t")
    assert "| DNN | HMM | 4 | 2 | 2 | 0 | 50% | 1.000 |" in md
    assert "| DNN | HMM | 11 | 6 | 1 | 0.545 |" in md


def _definition(root: Path, n: int, with_reference: bool = True, video: bool = False) -> Path:
    """A definition over n sentences of systems A and B (tiny mp4s where ``video``, else bytes,
    with no durations)."""
    files = {}
    for i, s in enumerate(("A", "B") + (("reference",) if with_reference else ())):
        files[s] = {}
        for k in range(n):
            p = root / "video" / s / f"u{k:02d}.mp4"
            if video:
                make_video(p, seconds=0.4, seed=100 * i + k, with_audio=True)
            else:
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(f"{s}{k}".encode())
            files[s][f"u{k:02d}"] = p
    ref = files.pop("reference", None)
    definition.build(
        root / "test.json", files, {u: f"sentence {u}" for u in files["A"]}, reference=ref, seed=7, durations=video
    )
    return root / "test.json"


def test_assignments_balanced_and_reproducible(tmp_path):
    d = definition.load(_definition(tmp_path, 50))
    for n_pairs in (20, 21):
        left_a = total = 0
        seen = {u: 0 for u in d.utts}
        for viewer in range(1, 401):
            trials = assign(d, viewer_seed(d.seed, viewer), n_pairs, attention=1)
            tests = [t for t in trials if t.kind == "test"]
            assert len(tests) == n_pairs and len({t.utt for t in tests}) == n_pairs  # no sentence twice
            att = [t for t in trials if t.kind == "attention"]
            assert len(att) == 1 and att[0].position > 0 and "reference" in (att[0].left, att[0].right)
            left_a += sum(t.left == "A" for t in tests)
            total += len(tests)
            for t in tests:
                seen[t.utt] += 1
            if n_pairs == 20:  # balanced within each viewer
                assert sum(t.left == "A" for t in tests) == 10
        assert 0.47 < left_a / total < 0.53, left_a / total
        expected = 400 * n_pairs / 50
        assert all(0.6 * expected < c < 1.4 * expected for c in seen.values()), seen
    # the seed reproduces the draw; another seed draws another
    s = viewer_seed(d.seed, 3)
    assert assign(d, s, 20, 1) == assign(d, s, 20, 1)
    assert assign(d, s, 20, 1) != assign(d, viewer_seed(d.seed, 4), 20, 1)
    # the store keeps each viewer's seed and the draw it gave
    store = Store(tmp_path / "votes.sqlite", d, 20, 1)
    v, _ = store.new_viewer()
    assert store.assignments(v) == assign(d, store.seed(v), 20, 1)
    with sqlite3.connect(tmp_path / "votes.sqlite") as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_definition_whose_hashes_do_not_match_is_refused(tmp_path):
    path = _definition(tmp_path / "pkg", 4)
    definition.load(path)
    victim = tmp_path / "pkg/video/B/u02.mp4"
    victim.write_bytes(b"another video")
    with pytest.raises(ValueError, match=r"the video of B for u02 .*u02\.mp4.* has SHA-256"):
        definition.load(path)
    proc = subprocess.run(
        [sys.executable, "-m", "vsynth.bin.abtest_serve", "--db", str(tmp_path / "v.sqlite"), "--port", "1", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1 and "abtest_serve: ERROR:" in proc.stderr and "u02.mp4" in proc.stderr, proc.stderr
    assert not (tmp_path / "v.sqlite").exists()  # refused before anything was stored
    victim.unlink()
    with pytest.raises(ValueError, match="does not exist"):
        definition.load(path)
    # two systems with the same video for a sentence make no pair to judge
    same = tmp_path / "same"
    for s in ("A", "B"):
        (same / s).mkdir(parents=True)
        (same / s / "u0.mp4").write_bytes(b"one video")
    with pytest.raises(ValueError, match="the videos of A and B for u0 are the same"):
        definition.build(same / "test.json", {s: {"u0": same / s / "u0.mp4"} for s in ("A", "B")})
    assert not (same / "test.json").exists()
    # a database of another test is refused
    other = _definition(tmp_path / "other", 3)
    Store(tmp_path / "w.sqlite", definition.load(other))
    with pytest.raises(ValueError, match="another test definition"):
        Store(tmp_path / "w.sqlite", definition.load(_definition(tmp_path / "third", 5)))


LETTERS = "bcdfgjklmnpqrstuvxyz"
DIGITS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"]


def _mouth_video(path: Path, seconds: float, seed: int, texture: float) -> None:
    """A tiny talking "mouth" (an ellipse opening and closing on a grey face) with ``texture``
    levels of noise (a render: little; a camera: more), a 220 Hz voice, as the renderer writes."""
    import cv2
    import numpy as np

    from vsynth.aam.render import write_video

    rng = np.random.default_rng(seed)
    n = int(seconds * 25)
    frames = []
    for k in range(n):
        f = np.full((64, 96, 3), 150, np.uint8)
        opening = int(4 + 10 * abs(np.sin(2 * np.pi * (k / 25) * (2 + seed % 3))))
        cv2.ellipse(f, (48, 40), (18, opening), 0, 0, 360, (40, 20, 90), -1)
        f = np.clip(f + rng.normal(0, texture, f.shape), 0, 255).astype(np.uint8)
        frames.append(f)
    t = np.arange(int(seconds * 16000)) / 16000
    voice = (6000 * np.sin(2 * np.pi * 220 * t) * (np.sin(2 * np.pi * 4 * t) > 0)).astype(np.int16)
    write_video(path, frames, 25, voice, 16000)


def _renders(root: Path, n: int, seconds: float = 0.4) -> dict:
    """Tiny "renders" of systems A and B and "real recordings" of n GRID-like sentences (each its
    own movement), with a video.scp and a text."""
    root.mkdir(parents=True, exist_ok=True)
    dirs = {}
    scp, text = [], []
    for i, s in enumerate(("A", "B", "real")):
        dirs[s] = root / s
        dirs[s].mkdir(parents=True, exist_ok=True)
        for k in range(n):
            utt = f"u{k:02d}"
            _mouth_video(dirs[s] / f"{utt}.mp4", seconds, 100 * i + k, texture=12.0 if s == "real" else 1.0)
            if s == "real":
                scp.append(f"{utt} {dirs[s] / f'{utt}.mp4'}")
                text.append(f"{utt} bin blue at {LETTERS[k % len(LETTERS)]} {DIGITS[(3 * k) % 10]} please")
    (root / "video.scp").write_text("\n".join(scp) + "\n")
    (root / "text").write_text("\n".join(text) + "\n")
    return dirs


def _package(root: Path, mode: str, n: int, extra: list[str] = (), seconds: float = 0.4) -> Path:
    """A test of the tiny renders packaged by the real packager (every stimulus re-encoded)."""
    from vsynth.bin import abtest_package

    dirs = _renders(root / "renders", n, seconds)
    out = root / mode / "test.json"
    args = ["--mode", mode, "--video-scp", str(root / "renders/video.scp"), "--text", str(root / "renders/text")]
    abtest_package.main([*args, "--seed", "7", *extra, str(out), f"A={dirs['A']}", f"B={dirs['B']}"])
    return out


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    """Six sentences of two systems and the real recordings, packaged as stage 14 does."""
    return _package(tmp_path_factory.mktemp("abtest"), "ab", 6)


def _votes(db: Path) -> int:
    with sqlite3.connect(db) as c:
        return c.execute("SELECT COUNT(*) FROM votes").fetchone()[0]


def _raw(url: str, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
    """A request sent exactly as written (no client-side normalisation of the path)."""
    host, port = url.rsplit("/", 1)[-1].split(":")
    c = http.client.HTTPConnection(host, int(port), timeout=30)
    c.request(method, path, body=body, headers=headers or {})
    r = c.getresponse()
    out = r.status, r.read()
    c.close()
    return out


def _raw_socket(url: str, data: bytes, read: int = 4096) -> bytes:
    import socket

    host, port = url.rsplit("/", 1)[-1].split(":")
    with socket.create_connection((host, int(port)), timeout=30) as sock:
        sock.sendall(data)
        return sock.recv(read)


def test_server_refuses_bad_votes_and_forged_ids_and_keeps_votes_over_a_restart(package, tmp_path):
    import os

    db = tmp_path / "votes.sqlite"
    d = definition.load(package)
    with Server(package, db, ["--pairs", "4", "--attention", "1"], log=tmp_path / "server.log") as srv:
        v = HttpViewer(srv.url)
        v.start()
        token = v.cookies["vsynth_viewer"]
        first = v.next()
        assert first["total"] == 5 and first["done"] == 0
        pos = first["trial"]["position"]
        # the play-through rule, on the server's clock: a vote before it, an end too soon, an end
        # without a start are refused; a start, the stimulus's duration, an end open the vote
        assert v.vote(pos, "left") == (409, {"error": f"trial {pos} has not been played through yet"})
        assert v.played(pos, "end")[0] == 409
        assert v.played(pos, "start")[0] == 200
        status, out = v.played(pos, "end")
        assert status == 409 and "not played through" in out["error"], out
        v.watch(first["trial"])
        assert v.vote(pos, "left")[0] == 200
        stored = _votes(db)
        assert stored == 1
        with sqlite3.connect(db) as c:
            assert c.execute("SELECT plays FROM votes").fetchone()[0] == 2  # the server's count of starts
        second = v.next()["trial"]  # shown, not played
        jar = f"vsynth_viewer={token}; vsynth_csrf={v.csrf}"
        js = {"Content-Type": "application/json", "Cookie": jar, "X-CSRF-Token": v.csrf}
        vote = json.dumps({"position": second["position"], "choice": "left"})
        cases = {
            "a second vote for the same pair": (409, json.dumps({"position": pos, "choice": "right"}), js),
            "a pair not played through": (409, vote, js),
            "a pair not assigned to the viewer": (404, json.dumps({"position": 99, "choice": "left"}), js),
            "an assigned pair not shown yet": (409, json.dumps({"position": 4, "choice": "left"}), js),
            "a forged viewer id": (
                403,
                vote,
                {**js, "Cookie": f"vsynth_viewer=forged-0123456789abcdef; vsynth_csrf={v.csrf}"},
            ),
            "no viewer id": (401, vote, {**js, "Cookie": f"vsynth_csrf={v.csrf}"}),
            "no CSRF token": (403, vote, {k: x for k, x in js.items() if k != "X-CSRF-Token"}),
            "a wrong CSRF token": (403, vote, {**js, "X-CSRF-Token": "x" * 43}),
            "a cross-site Origin": (403, vote, {**js, "Origin": "http://evil.example"}),
            "a cross-site fetch": (403, vote, {**js, "Sec-Fetch-Site": "cross-site"}),
            "no preference, not offered": (400, json.dumps({"position": 1, "choice": "none"}), js),
            "a position that is not an integer": (400, json.dumps({"position": "1", "choice": "left"}), js),
            "a boolean position": (400, json.dumps({"position": True, "choice": "left"}), js),
            "an oversized position": (400, json.dumps({"position": 10**30, "choice": "left"}), js),
            "a negative position": (400, json.dumps({"position": -1, "choice": "left"}), js),
            "deeply nested JSON": (400, "[" * 1010 + "]" * 1010, js),
            "malformed JSON": (400, '{"position": 1, "choice": ', js),
            "a JSON list": (400, "[1, 2]", js),
            "not JSON at all": (
                415,
                "position=1&choice=left",
                {**js, "Content-Type": "application/x-www-form-urlencoded"},
            ),
            "a body over the vote's limit": (
                413,
                json.dumps({"position": 1, "choice": "left", "pad": "x" * 10_000}),
                js,
            ),
            "a body over the server's limit": (
                413,
                json.dumps({"position": 1, "choice": "left", "pad": "x" * 100_000}),
                js,
            ),
        }
        for what, (status, body, headers) in cases.items():
            for path in ("/api/vote", "/api/played"):
                if path == "/api/played" and status not in (401, 403, 413, 415):
                    continue
                got, out = _raw(srv.url, "POST", path, body.encode(), headers)
                assert got == status, (what, path, got, out)
                if len(body) < 60_000:  # the app's errors are JSON; waitress refuses the largest itself
                    assert "error" in json.loads(out), (what, out)
                assert b"Traceback" not in out, what
                assert _votes(db) == stored, what
        # a body of 1 GiB is refused on its Content-Length, with only its first kilobyte sent
        answer = _raw_socket(
            srv.url,
            b"POST /api/vote HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 1073741824\r\n\r\n" + b"x" * 1024,
        )
        assert answer.startswith(b"HTTP/1.1 413"), answer[:200]
        # starting and resuming are state changes: they need the page's token, and a resume link
        # only offers to continue (a cross-site link cannot swap the viewer)
        assert _raw(srv.url, "POST", "/start", b"", {"Content-Type": "application/x-www-form-urlencoded"})[0] == 403
        stranger = HttpViewer(srv.url)
        status, page = stranger.request(f"/resume/{token}")
        assert status == 200 and b'id="resume"' in page and "vsynth_viewer" not in stranger.cookies
        assert stranger.request("/resume", f"token={token}".encode(), method="POST")[0] == 403  # no token
        status, _ = stranger.request(
            "/resume",
            f"token={token}&csrf={stranger.csrf}".encode(),
            {"Content-Type": "application/x-www-form-urlencoded"},
        )
        assert status == 200 and stranger.cookies["vsynth_viewer"] == token
        # headers: no framing, no inline script, no sniffing; cookies HttpOnly and SameSite
        c = http.client.HTTPConnection(*srv.url.rsplit("/", 1)[-1].split(":"), timeout=30)
        c.request("GET", "/")
        r = c.getresponse()
        r.read()
        assert r.getheader("X-Frame-Options") == "DENY" and "frame-ancestors 'none'" in r.getheader(
            "Content-Security-Policy"
        )
        assert "script-src 'self'" in r.getheader("Content-Security-Policy")
        assert r.getheader("X-Content-Type-Options") == "nosniff"
        cookie = r.getheader("Set-Cookie")
        assert "vsynth_csrf=" in cookie and "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert "Secure" not in cookie  # plain HTTP without --secure-cookies
        c.close()
        # only the definition's files are served, by their hash
        sha = d.sentences[0].videos["A"].sha256
        assert _raw(srv.url, "GET", f"/video/{sha}.mp4")[0] == 200
        status, body = _raw(srv.url, "GET", f"/video/{sha}.mp4", headers={"Range": "bytes=0-9"})
        assert status == 206 and len(body) == 10  # ranges, which browsers' video players ask for
        for path in (
            "/video/../../../../etc/passwd",
            "/video/..%2F..%2F..%2Fetc%2Fpasswd",
            "/video/%2e%2e/test.json",
            "/video/test.json",
            "/video/" + "0" * 64 + ".mp4",
            "/video/" + sha.upper() + ".mp4",
            "/../test.json",
            "/video/video/A/u00.mp4",
        ):
            status, body = _raw(srv.url, "GET", path)
            assert status in (400, 404), (path, status)
            assert b"root:" not in body and b'"sentences"' not in body, path
        assert _raw(srv.url, "GET", "/resume/forged-token")[0] == 403
        # a video changed after packaging (same size, its mtime put back) is not served, and the
        # viewer's page says which trial is unavailable
        victim = d.by_hash[second["left"].rsplit("/", 1)[1][:64]].path
        saved, st = victim.read_bytes(), victim.stat()
        victim.write_bytes(saved[:-100] + bytes(b ^ 1 for b in saved[-100:]))
        os.utime(victim, ns=(st.st_atime_ns, st.st_mtime_ns))
        try:
            assert victim.stat().st_size == st.st_size and victim.stat().st_mtime_ns == st.st_mtime_ns
            assert _raw(srv.url, "GET", second["left"])[0] == 410
            status, page = v.request("/trial")
            assert status == 503 and b"Trial 2 of 5 (sentence " in page and b"cannot be shown" in page, page
        finally:
            victim.write_bytes(saved)
        v.watch(second)
        assert v.vote(second["position"], "right")[0] == 200
    # the server is gone; its votes are not
    assert _votes(db) == 2
    with Server(package, db, ["--pairs", "4", "--attention", "1"], log=tmp_path / "server.log") as srv:
        v.url = srv.url  # the same viewer (their cookie), on the restarted server
        n = v.next()
        assert n["done"] == 2 and n["trial"]["position"] == 2  # resumed where they left off
        status, csv = v.request("/export.csv")
        assert status == 200 and csv.decode().count("\n") == 3 and token not in csv.decode()
        status, page = v.request("/results")
        assert status == 200 and b"Majority wins" in page
    log = (tmp_path / "server.log").read_text()
    assert "Traceback" not in log, log[-3000:]
    assert "WARNING: no admin key" in log


def test_server_refuses_unsafe_admin_settings_and_serves_results_behind_a_key(package, tmp_path):
    def serve(*args: str) -> subprocess.CompletedProcess:
        cmd = [sys.executable, "-m", "vsynth.bin.abtest_serve", "--db", str(tmp_path / "v.sqlite"), *args, str(package)]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=60)

    for args, says in (
        (["--admin-key", ""], "an empty admin key is refused"),
        (["--admin-key", "abc&def#ghijklmnop"], "URL-safe characters"),
        (["--admin-key", "short"], "16 to 128"),
        (["--host", "0.0.0.0"], "open to anyone on a public address"),
    ):
        proc = serve(*args, "--port", "1")
        assert proc.returncode == 1 and says in proc.stderr, (args, proc.stderr[-1500:])
    assert not (tmp_path / "v.sqlite").exists()  # refused before anything was stored
    log = tmp_path / "auto.log"
    with Server(package, tmp_path / "k.sqlite", ["--admin-key", "auto", "--secure-cookies"], log=log) as srv:
        key = log.read_text().split("/results?key=", 1)[1].split()[0]
        v = HttpViewer(srv.url)
        assert v.request("/results")[0] == 403 and v.request("/export.csv")[0] == 403
        assert v.request(f"/results?key={key}x")[0] == 403
        status, page = v.request(f"/results?key={key}")
        assert status == 200 and f"/export.csv?key={key}".encode() in page
        assert v.request("/export.csv", headers={"X-Admin-Key": key})[0] == 200
        c = http.client.HTTPConnection(*srv.url.rsplit("/", 1)[-1].split(":"), timeout=30)
        c.request("GET", "/")
        r = c.getresponse()
        r.read()
        assert "Secure" in r.getheader("Set-Cookie")
        c.close()
    # behind a TLS proxy: the scheme and the client's address from its headers; new viewers limited
    args = ["--trusted-proxy", "127.0.0.1", "--viewers-per-minute", "3", "--client-viewers", "0"]
    with Server(package, tmp_path / "p.sqlite", args, log=tmp_path / "p.log") as srv:
        c = http.client.HTTPConnection(*srv.url.rsplit("/", 1)[-1].split(":"), timeout=30)
        c.request("GET", "/", headers={"X-Forwarded-Proto": "https", "X-Forwarded-For": "203.0.113.7"})
        r = c.getresponse()
        r.read()
        assert "Secure" in r.getheader("Set-Cookie") and r.getheader("Strict-Transport-Security")
        c.close()
        got = []
        for k in range(4):
            v = HttpViewer(srv.url)
            v.request("/")
            status, page = v.request(
                "/start", f"csrf={v.csrf}".encode(), {"Content-Type": "application/x-www-form-urlencoded"}, "POST"
            )
            got.append(status)
        assert got == [200, 200, 200, 429], got  # 3 a minute overall
    with sqlite3.connect(tmp_path / "p.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM viewers").fetchone()[0] == 3


def test_fifty_concurrent_viewers_each_vote_stored_once(package, tmp_path):
    db = tmp_path / "votes.sqlite"
    d = definition.load(package)
    systems_of = systems_by_hash(d)
    results, errors = {}, []
    args = ["--pairs", "3", "--attention", "1", "--threads", "16", "--viewers-per-minute", "0"]
    with Server(package, db, args, log=tmp_path / "s.log") as srv:
        barrier = threading.Barrier(50, timeout=60)

        def viewer(k: int) -> None:
            try:
                barrier.wait()
                results[k] = http_panel_viewer(
                    srv.url,
                    systems_of,
                    Preference("A", 0.8),
                    seed=k,
                    max_trials=20,
                    source=f"127.0.1.{k + 1}",
                )
            except Exception as e:  # noqa: BLE001 - reported below
                errors.append(f"viewer {k}: {e!r}")

        threads = [threading.Thread(target=viewer, args=(k,)) for k in range(50)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        assert not any(t.is_alive() for t in threads)
    assert not errors, errors[:5]
    assert sum(len(c) for c in results.values()) == 50 * 4
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT COUNT(*) FROM votes").fetchone()[0] == 50 * 4
        assert c.execute("SELECT COUNT(*) FROM (SELECT DISTINCT viewer_id, position FROM votes)").fetchone()[0] == 200
        assert c.execute("SELECT COUNT(*) FROM viewers").fetchone()[0] == 50
        # every vote's pair was assigned to its viewer and shown before it was cast
        assert (
            c.execute(
                "SELECT COUNT(*) FROM votes v JOIN assignments a USING (viewer_id, position) "
                "WHERE a.first_shown_at IS NOT NULL AND a.first_shown_at <= v.voted_at"
            ).fetchone()[0]
            == 200
        )
    assert "Traceback" not in (tmp_path / "s.log").read_text()
    # the analysis tool on these votes: the attentive panel passed every check
    out = tmp_path / "results"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "vsynth.bin.abtest_analyse",
            "--csv",
            str(tmp_path / "votes.csv"),
            str(package),
            str(db),
            str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    r = json.loads((out / "results.json").read_text())
    assert r["attention"]["checks"] == r["attention"]["passed"] == 50
    counts = r["quality"]["counts"]  # fifty attentive viewers from fifty clients
    assert counts["failed-check"] == counts["burst"] == counts["one-sided"] == 0, r["quality"]
    # they answered the moment each play-through ended, so the server's own latency is what the store
    # timed; a loaded machine may stretch it past FAST_S for some viewers. The flags must agree with
    # the stored times, whatever they are, and the headline must leave out exactly the flagged viewers
    with sqlite3.connect(db) as c:
        gaps: dict[str, list[float]] = {}
        for v, through, voted in c.execute(
            "SELECT v.viewer_id, a.played_through_at, v.voted_at "
            "FROM votes v JOIN assignments a USING (viewer_id, position)"
        ):
            gaps.setdefault(str(v), []).append(
                datetime.fromisoformat(voted).timestamp() - datetime.fromisoformat(through).timestamp()
            )
    fast = {v for v, g in gaps.items() if sorted(g)[len(g) // 2] < quality.FAST_S}
    assert min(min(g) for g in gaps.values()) >= 0  # every vote came after its play-through
    assert {v for v, f in r["quality"]["per_viewer"].items() if "too-fast" in f} == fast
    assert counts["too-fast"] == len(fast) and r["pairs"][0]["pooled"]["n"] == 3 * (50 - len(fast))
    pooled = r["all_viewers"]["pairs"][0]["pooled"]
    assert pooled["n"] == 150 and (out / "preference.png").stat().st_size > 5000
    assert pooled["ci95"][0] < 0.8 < pooled["ci95"][1]  # the planted 80% recovered
    assert "## Majority wins" in (out / "RESULTS.md").read_text()
    # the CSV export analyses to the same figures
    again = tmp_path / "again"
    subprocess.run(
        [sys.executable, "-m", "vsynth.bin.abtest_analyse", str(package), str(tmp_path / "votes.csv"), str(again)],
        check=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert json.loads((again / "results.json").read_text()) == r


def ab_through_chromium(driver, package: Path, tmp_path: Path) -> None:
    """A viewer votes through the real A/B page in headless Chromium (``driver``): both videos play
    together, the answers wait for the play-through, the start page shows the progress, the results
    page its plot (called by tests/test_viewing.py's browser test, one browser for every mode)."""
    db = tmp_path / "votes.sqlite"
    d = definition.load(package)
    shots = tmp_path / "shots"
    shots.mkdir(parents=True)
    with Server(package, db, ["--pairs", "3", "--attention", "1"], log=tmp_path / "server.log") as srv:
        # the browser plays the recipe's H.264 + AAC mp4s
        driver.get(srv.url + "/")
        assert (
            driver.execute_script(
                "return document.createElement('video').canPlayType('video/mp4; codecs=\"avc1.42E01E, mp4a.40.2\"')"
            )
            == "probably"
        )
        drifts = []
        n = browser_viewer(
            driver, srv.url, systems_by_hash(d), Preference("A", 1.0), seed=1, screenshots=shots, drifts=drifts
        )
        assert n == 4
        # both videos played together: the page's own samples of their offset stay under 2.5 frames
        sampled = [x for x in drifts if x is not None]
        assert sampled and max(sampled) < 0.1, drifts
        assert driver.find_element("id", "done").is_displayed()
        # the start page now says how far this viewer got
        driver.get(srv.url + "/")
        assert "answered 4 of 4" in driver.find_element("id", "progress").text
        driver.get(srv.url + "/results")
        assert "1 viewers" in driver.find_element("id", "counts").text
        assert driver.execute_script("return document.getElementById('plot').naturalWidth") > 100
        driver.save_screenshot(str(shots / "results.png"))
    with sqlite3.connect(db) as c:
        rows = c.execute(
            "SELECT a.kind, a.left_system, a.right_system, v.chosen, v.plays FROM votes v "
            "JOIN assignments a USING (viewer_id, position)"
        ).fetchall()
    assert len(rows) == 4
    for kind, left, right, chosen, plays in rows:
        assert plays == 1  # the viewer played each pair once before answering
        assert chosen == ("reference" if kind == "attention" else "A")
    for name in ("start.png", "pair.png", "results.png"):
        assert (shots / name).stat().st_size > 5000
    assert shutil.which("chromium") or Path("/usr/bin/chromium").exists()


def test_no_preference_setting_admin_key_and_results_without_votes(tmp_path):
    from vsynth.abtest.app import Settings, create_app

    d = definition.load(_definition(tmp_path / "pkg", 4))
    settings = Settings(n_pairs=2, allow_none=True, admin_key="s3cret-0123456789", require_play=False)
    app = create_app(d, tmp_path / "votes.sqlite", settings)
    c = app.test_client()
    # the results exist before any vote, behind the key
    assert c.get("/results").status_code == 403 and c.get("/export.csv").status_code == 403
    page = c.get("/results?key=s3cret-0123456789")
    assert page.status_code == 200 and b"0 votes from 0 viewers" in page.data
    assert c.get("/results/plot.png?key=s3cret-0123456789").data[:4] == b"\x89PNG"
    empty = analysis.analyse([], d.pairs)
    assert empty["pairs"][0]["pooled"]["share"] is None and "| A | B | 0 | 0 | 0 | 0 | - | - |" in analysis.markdown(
        empty
    )
    # "no preference" is an answer where the setting offers it, and is stored as no system
    start = c.get("/").data
    assert b"You will see 2 pairs" in start and b"Turn your sound on" in start and b'id="minutes"' in start
    assert b"In which video do the lips match the voice better?" in start  # one question
    many = create_app(d, tmp_path / "many.sqlite", Settings(n_pairs=20, require_play=False)).test_client()
    assert b"You will see 4 pairs" in many.get("/").data  # no more pairs than the test has sentences
    csrf = c.get_cookie("vsynth_csrf").value
    assert c.post("/start").status_code == 403  # no token
    assert c.post("/start", data={"csrf": csrf}).status_code == 303
    page = c.get("/trial").data.decode()
    assert 'id="vote-none"' in page and "1 of 2" in page and "<script>" not in page  # no inline script
    first = c.get("/api/next").get_json()["trial"]["position"]
    h = {"X-CSRF-Token": csrf}
    assert c.post("/api/vote", json={"position": first, "choice": "none"}, headers=h).status_code == 200
    second = c.get("/api/next").get_json()
    assert second["done"] == 1 and second["trial"]["position"] == first + 1
    rows = Store(tmp_path / "votes.sqlite", d).rows()
    assert [(r["choice"], r["chosen"]) for r in rows] == [("none", None)]
    full = analysis.analyse(rows, d.pairs)
    assert full["quality"]["per_viewer"] == {"1": ["too-fast"]}  # answered at once, without playing
    r = analysis.analyse(rows, d.pairs, exclude_failed=False)["pairs"][0]
    assert r["no_preference"] == 1 and r["pooled"]["n"] == 0
    # a video without a duration cannot be held to the play-through rule
    with pytest.raises(ValueError, match="no duration"):
        create_app(d, tmp_path / "x.sqlite", Settings())

"""The HTTP service (vsynth serve) started for real on a free loopback port, its bad-input cases, and
stopped: called by tests/test_recipe.py's package test, which has a package to serve."""

from __future__ import annotations

import json
import signal
import struct
import subprocess
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

KEY = "test-key-0123456789"
SLOW_S = 4  # the service's --request-timeout in check_service: seconds to send a whole request


def _wav(seconds: float, rate: int = 16000, bits: int = 16, fill: int = 0) -> bytes:
    """A PCM WAV of ``seconds`` (mono); a real one, header and samples."""
    block = bits // 8
    n = int(seconds * rate)
    data = bytes([fill]) * (n * block)
    fmt = struct.pack("<HHIIHH", 1, 1, rate, rate * block, block, bits)
    return b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt + \
        b"data" + struct.pack("<I", len(data)) + data


def request(url: str, body: bytes | None = None, ctype: str | None = None, key: str | None = KEY,
            method: str | None = None, timeout: float = 120) -> tuple[int, dict, bytes]:
    headers = {}
    if ctype:
        headers["Content-Type"] = ctype
    if key:
        headers["X-API-Key"] = key
    method = method or ("POST" if body is not None else "GET")
    req = urllib.request.Request(url, data=body, headers=headers, method=method)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def start(vsynth: str, package: Path, work: Path, *extra: str) -> tuple[subprocess.Popen, str]:
    (work / "key").write_text(KEY + "\n")
    (work / "requests.log").unlink(missing_ok=True)
    proc = subprocess.Popen([vsynth, "serve", "--model", str(package), "--port", "0", "--api-key-file",
                             str(work / "key"), "--log-file", str(work / "requests.log"), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=work)
    deadline = time.time() + 120
    while time.time() < deadline:
        line = proc.stdout.readline()
        if "listening on " in line:
            return proc, line.rsplit("listening on ", 1)[1].strip()
        if not line and proc.poll() is not None:
            raise AssertionError(f"vsynth serve exited {proc.returncode}: {proc.stderr.read()[-2000:]}")
    proc.kill()
    raise AssertionError("vsynth serve did not start in 120 s")


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM, and the service must exit 0 within 20 s."""
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("vsynth serve did not stop on SIGTERM") from None
    assert proc.returncode == 0, proc.stderr.read()[-2000:]


def check_service(vsynth: str, package: Path, work: Path, grid_wav: tuple[Path, str] | None = None) -> None:
    proc, url = start(vsynth, package, work, "--workers", "1", "--queue", "0", "--request-timeout", str(SLOW_S))
    try:
        assert url.startswith("http://127.0.0.1:"), url
        status, _, body = request(f"{url}/healthz", key=None)  # no key needed to see it is up
        assert status == 200 and json.loads(body)["status"] == "ok", body
        status, _, body = request(f"{url}/openapi.json")
        spec = json.loads(body)
        assert status == 200 and "/v1/animate" in spec["paths"] and "audio/wav" in json.dumps(spec["paths"])
        animate = f"{url}/v1/animate"
        text = json.dumps({"text": "Good morning.", "fps": 25}).encode()
        status, headers, body = request(animate, text, "application/json")
        doc = json.loads(body)
        assert status == 200 and [w["symbol"] for w in doc["words"]] == ["good", "morning"], body[:500]
        frames = round(doc["duration"] * 25)
        assert abs(len(doc["landmarks"]) - frames) <= 1 and len(doc["landmarks"][0]) == 34
        assert len(doc["curves"]["lip_opening"]) == len(doc["landmarks"]) and doc["visemes"]["cues"]
        assert "X-Request-Id" in headers or "x-request-id" in headers
        mp4 = json.dumps({"text": "Good morning.", "format": "mp4"}).encode()
        status, headers, body = request(animate, mp4, "application/json")
        assert status == 200 and headers["content-type"] == "video/mp4" and body[4:8] == b"ftyp"
        import ctypes.util

        if ctypes.util.find_library("espeak-ng"):  # spoken by eSpeak NG: the mp4 carries its voice
            spoken = json.dumps({"text": "Good morning.", "format": "mp4", "speak": "espeak", "voice": "en-gb"})
            status, headers, body = request(animate, spoken.encode(), "application/json")
            assert status == 200 and body[4:8] == b"ftyp" and b"mp4a" in body, body[:300]
            spoken = json.dumps({"text": "Good morning.", "speak": "espeak", "voice": "xx-none"})
            status, _, body = request(animate, spoken.encode(), "application/json")
            assert status == 422 and b"no voice" in body, body[:300]
        # Bad input: a clear 4xx each, the reason named.
        cases = [
            ("no API key", dict(body=text, ctype="application/json", key=None), 401, "API key"),
            ("a wrong API key", dict(body=text, ctype="application/json", key="nope"), 401, "API key"),
            ("empty text", dict(body=b'{"text": ""}', ctype="application/json"), 422, "text"),
            ("over-long text", dict(body=json.dumps({"text": "word " * 400}).encode(), ctype="application/json"), 422,
             "at most 1000"),
            ("emoji only", dict(body=json.dumps({"text": "\U0001F600\U0001F389"}).encode(), ctype="application/json"),
             422, "unsupported character"),
            ("unknown fields", dict(body=b'{"text": "hi", "volume": "loud"}', ctype="application/json"), 422, "volume"),
            ("a voice that is no name", dict(body=b'{"text": "hi", "speak": "espeak", "voice": "en us; rm"}',
                                             ctype="application/json"), 422, "voice"),
            ("an unknown TTS", dict(body=b'{"text": "hi", "speak": "festival"}', ctype="application/json"), 422,
             "speak"),
            ("not JSON", dict(body=b'{"text": ', ctype="application/json"), 422, "JSON"),
            ("fps out of range", dict(body=b'{"text": "hi", "fps": 1000}', ctype="application/json"), 422, "fps"),
            ("wrong content type", dict(body=b"hello", ctype="text/plain"), 415, "text/plain"),
            ("non-audio upload", dict(body=b"\x89PNG\r\n\x1a\n" + bytes(2000), ctype="audio/wav"), 422, "not a WAV"),
            ("a truncated wav", dict(body=_wav(2.0)[: 20000], ctype="audio/wav"), 422, "truncated"),
            ("a 2 h recording", dict(body=_wav(7200, rate=1000, bits=8, fill=128), ctype="audio/wav"), 422, "7200 s"),
            ("a 50 MB body", dict(body=bytes(50 * 1024 * 1024), ctype="audio/wav"), 413, "bytes"),
        ]
        for name, kw, code, words in cases:
            status, _, body = request(animate, **kw)
            assert status == code and words in body.decode(), (name, status, body[:300])
        assert request(f"{url}/v1/animate", key=None, method="GET")[0] in (401, 405)
        if grid_wav is not None:  # a real recording and its transcript: forced alignment, then the animation
            wav, transcript = grid_wav
            status, _, body = request(f"{animate}?transcript={urllib.request.quote(transcript)}", wav.read_bytes(),
                                      "audio/wav")
            doc = json.loads(body)
            assert status == 200 and doc["timing"] == "audio" and " ".join(w["symbol"] for w in doc["words"]) == \
                transcript, body[:300]
        # Overload: one request running, none may wait (--queue 0): the next is 503, not a pile-up.
        long = json.dumps({"text": "Good morning. " * 12, "format": "mp4"}).encode()
        slow: list = []
        t = threading.Thread(target=lambda: slow.append(request(animate, long, "application/json")))
        t.start()
        deadline = time.time() + 30
        while json.loads(request(f"{url}/healthz", key=None)[2])["running_or_waiting"] == 0:
            assert time.time() < deadline, "the long request never started"
            time.sleep(0.01)
        status, headers, body = request(animate, text, "application/json")
        assert status == 503 and headers.get("retry-after") == "1", (status, body)
        t.join()
        assert slow[0][0] == 200, slow[0][:2]
        assert request(animate, text, "application/json")[0] == 200  # served again once free
        _slow_clients(url)
    finally:
        stop(proc)
    log = [json.loads(line) for line in (work / "requests.log").read_text().splitlines()]
    requests = [e for e in log if "event" not in e]
    statuses = [e["status"] for e in requests if e["path"] == "/v1/animate"]
    assert {200, 401, 413, 415, 422, 503} <= set(statuses) and all("ms" in e and "id" in e for e in requests)
    assert sum(e.get("event") == "request_timeout" for e in log) >= 4, log[-6:]


def _slow_clients(url: str) -> None:
    """Slow clients, the slow-loris attack (uvicorn alone keeps them for ever, resetting its timeout
    on every byte): headers trickled a line every 0.5 s, a body that stalls, and a connection that
    sends nothing are each closed once the request deadline has passed, while the service answers
    others; a request delivered within it is served."""
    import socket
    from urllib.parse import urlsplit

    from vsynth.abtest.simulate import slow_client

    u = urlsplit(url)
    spans: list = []
    until = time.monotonic() + 5 * SLOW_S
    trickles = [threading.Thread(target=slow_client, args=(url, None, 0.5, until, spans)) for _ in range(2)]

    def held(first: bytes) -> float:
        """Seconds until the service closes a connection that sent ``first`` and then nothing."""
        t0 = time.monotonic()
        with socket.create_connection((u.hostname, u.port), timeout=5 * SLOW_S) as s:
            s.sendall(first)
            try:
                while s.recv(4096):
                    pass
            except (socket.timeout, ConnectionError):
                return float("inf")
        return time.monotonic() - t0

    stalled: list = []
    others = [threading.Thread(target=lambda f=f: stalled.append(held(f)))
              for f in (b"", b"POST /v1/animate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                        b"X-API-Key: " + KEY.encode() + b"\r\nContent-Length: 100\r\n\r\n{\"text\": ")]
    for t in trickles + others:
        t.start()
    time.sleep(1)
    assert request(f"{url}/healthz", key=None)[0] == 200  # served while they hang on
    slow = json.dumps({"text": "Good morning."}).encode()
    with socket.create_connection((u.hostname, u.port), timeout=30) as s:  # within the deadline: served
        s.sendall(b"POST /v1/animate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nX-API-Key: " +
                  KEY.encode() + f"\r\nContent-Length: {len(slow)}\r\nConnection: close\r\n".encode())
        time.sleep(SLOW_S / 4)
        s.sendall(b"\r\n" + slow[:5])
        time.sleep(SLOW_S / 4)
        s.sendall(slow[5:])
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 200"), answer[:300]
    for t in trickles + others:
        t.join()
    for span in spans + stalled:
        assert span is not None and SLOW_S - 0.5 <= span <= 2 * SLOW_S + 1, (spans, stalled)

"""Live synthesis for real (issue 43): the service started on a free loopback port, its WebSocket
/v1/live driven by a real client (websocket-client) and its page by headless Chromium; stopped.
Called by tests/test_recipe.py's package test, which has a package with a streaming system."""

from __future__ import annotations

import base64
import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
from service_cases import KEY, request, start, stop

TEXT = "bin blue at f two now please, and place red by g nine soon."


def connect(url: str, key: str | None = KEY, rcvbuf: int | None = None, timeout: float = 60):
    from websocket import create_connection

    ws_url = url.replace("http://", "ws://") + "/v1/live" + (f"?key={key}" if key else "")
    opts = [(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)] if rcvbuf else []
    return create_connection(ws_url, timeout=timeout, sockopt=opts)


def closed_with(ws) -> tuple[int | None, str, list[dict]]:
    """Reads to the server's close: (close code, reason, the messages before it)."""
    from websocket import ABNF, WebSocketConnectionClosedException

    msgs = []
    while True:
        try:
            op, data = ws.recv_data(control_frame=True)
        except WebSocketConnectionClosedException:
            return None, "", msgs
        if op == ABNF.OPCODE_CLOSE:
            code = int.from_bytes(data[:2], "big") if len(data) >= 2 else None
            return code, data[2:].decode("utf-8", "replace"), msgs
        if op == ABNF.OPCODE_TEXT:
            msgs.append(json.loads(data))


def utterance(ws, first: dict, timing: dict | None = None) -> tuple[np.ndarray, dict, list[float]]:
    """Sends ``first``, reads frames to the end: (frames, the end message, arrival times); a typed
    text's timing message into ``timing``."""
    ws.send(json.dumps(first))
    frames, times = [], []
    while True:
        msg = json.loads(ws.recv())
        if msg["type"] == "timing":
            assert not frames, "the timings come before the frames"
            if timing is not None:
                timing.update(msg)
        elif msg["type"] == "frames":
            assert msg["start"] == len(frames), (msg["start"], len(frames))  # contiguous: none dropped
            frames += msg["aam"]
            times += [time.perf_counter()] * len(msg["aam"])
        elif msg["type"] == "end":
            return np.array(frames), msg, times
        else:
            raise AssertionError(msg)


def units(phones: list, words: list) -> list[tuple[list, list]]:
    """The arrival units of an utterance: (phones, words) of each word with its phones, or of a pause."""
    spoken = [w for w in words if w[2] not in ("sil", "sp")]
    out, i, k = [], 0, 0
    while i < len(phones):
        if phones[i][2] in ("sil", "sp"):
            out.append(([phones[i]], []))
            i += 1
            continue
        w, j = spoken[k], i
        while j < len(phones) and phones[j][2] not in ("sil", "sp") and phones[j][0] < w[1] - 1e-6:
            j += 1
        out.append((phones[i:j], [w]))
        i, k = j, k + 1
    return out


def check_live(vsynth: str, package: Path, work: Path, timed: dict, std: np.ndarray, expected: dict,
               recording: tuple[Path, str] | None = None) -> dict:
    """``timed``: an utterance's aligned phones and words ([start, end, symbol] rows); ``expected``:
    ``timed`` (the streaming system's offline synthesis of it, stage 9's), ``from_timing`` (the
    API's offline synthesis of given timings), ``long`` (the frames of the slow reader's sentence),
    to compare the streams with; ``recording``: a WAV and its transcript for the page to align and
    play. Returns figures for the caller's report."""
    proc, url = start(vsynth, package, work, "--live-idle-s", "3", "--live-send-timeout-s", "3",
                      "--live-streams", "12", "--request-timeout", "2")  # a WebSocket outlives the HTTP deadline
    figures = {}
    try:
        health = json.loads(request(f"{url}/healthz", key=None)[2])
        assert health["live_system"] == "D_stream", health
        # No key: refused, named.
        code, reason, msgs = closed_with(connect(url, key=None))
        assert code == 1008 and "API key" in msgs[-1]["error"], (code, msgs)
        ws = connect(url)
        ready = json.loads(ws.recv())
        assert ready["type"] == "ready" and ready["system"] == "D_stream" and ready["lookahead_ms"] == 160
        assert ready["audio"] is None  # no live acoustic model in this package: audio messages are refused
        deaf = connect(url)
        json.loads(deaf.recv())
        deaf.send(json.dumps({"type": "audio", "samples": "", "final": True}))
        code, _, msgs = closed_with(deaf)
        assert code == 1007 and "no acoustic model" in msgs[-1]["error"], (code, msgs)
        # Typed text, as fast as it is made: its timings first, then the frames, contiguous: those the
        # API's offline synthesis gives for the same timings.
        t0 = time.perf_counter()
        timing: dict = {}
        frames, end, times = utterance(ws, {"type": "text", "text": TEXT, "send": ["aam", "landmarks"]}, timing)
        figures["text_first_frame_ms"] = 1000 * (times[0] - t0)
        assert [w[2] for w in timing["words"] if w[2] not in ("sil", "sp")][:3] == ["bin", "blue", "at"], timing
        offline = expected["from_timing"](timing["phones"], timing["words"])
        assert end["frames"] == len(frames) == len(offline)
        assert np.abs((frames - offline) / std).max() < 1e-3
        # Phone timings in pieces (one arrival unit a message): frames leave before the utterance
        # ends, and they are the offline synthesis of the whole utterance (stage 9's).
        pieces = units(timed["phones"], timed["words"])
        got, early, ended = [], None, False
        ws.settimeout(0.05)
        for k, (ph, wd) in enumerate(pieces):
            ws.send(json.dumps({"type": "phones", "phones": ph, "words": wd, "final": k == len(pieces) - 1}))
            while True:
                try:
                    msg = json.loads(ws.recv())
                except Exception:  # noqa: BLE001 - nothing more yet (a timeout)
                    break
                assert msg["type"] in ("frames", "end"), msg
                if msg["type"] == "frames":
                    early = k if early is None else early
                    got += msg["aam"]
                ended = ended or msg["type"] == "end"
            time.sleep(0.02)
        ws.settimeout(60)
        while not ended:
            msg = json.loads(ws.recv())
            ended = msg["type"] == "end"
            assert msg["type"] in ("frames", "end"), msg
            got += msg.get("aam", [])
        assert early is not None and early < len(pieces) - 1, "no frame before the last unit came"
        got = np.array(got)
        assert got.shape == expected["timed"].shape and np.abs((got - expected["timed"]) / std).max() < 1e-3
        # The client closes mid-sentence (paced): the server stops, the service goes on.
        ws.send(json.dumps({"type": "text", "text": TEXT, "pace": True}))
        assert [json.loads(ws.recv())["type"] for _ in range(2)] == ["timing", "frames"]
        ws.close()
        # Bad input: an error message naming it, and a close with the code the protocol gives it.
        bad = [
            ("not JSON", "{oops", 1007, "not JSON"),
            ("an unknown type", json.dumps({"type": "sing"}), 1007, "type text, phones, audio or stop"),
            ("text over the limit", json.dumps({"type": "text", "text": "word " * 300}), 1009, "at most 1000"),
            ("empty text", json.dumps({"type": "text", "text": " "}), 1007, "non-empty"),
            ("a message over 64 KiB", json.dumps({"type": "text", "text": "x" * 70000}), 1009, "over 65536 bytes"),
            ("phones out of order", json.dumps({"type": "phones", "phones": [[0, 0.2, "sil"], [0.1, 0.3, "k"]],
                                                "words": [[0.1, 0.3, "k"]]}), 1007, "overlaps"),
            ("a gap between phones", json.dumps({"type": "phones", "phones": [[0, 0.2, "sil"], [0.3, 0.4, "sil"]]}),
             1007, "gap"),
            ("a phone in no word", json.dumps({"type": "phones", "phones": [[0, 0.2, "sil"], [0.2, 0.3, "k"]]}),
             1007, "in no word"),
            ("an unknown phone", json.dumps({"type": "phones", "phones": [[0, 0.2, "xx"]]}), 1007, "xx"),
            ("phones not as rows", json.dumps({"type": "phones", "phones": "sil"}), 1007, "[start, end, symbol]"),
            ("an utterance of no phones", json.dumps({"type": "phones", "phones": [], "final": True}), 1007,
             "no phones"),
        ]
        for name, raw, want, words in bad:
            ws = connect(url)
            json.loads(ws.recv())
            ws.send(raw)
            code, reason, msgs = closed_with(ws)
            errors = [m["error"] for m in msgs if m["type"] == "error"]
            assert code == want and errors and words in errors[0], (name, code, reason, msgs)
        ws = connect(url)
        json.loads(ws.recv())
        ws.send_binary(b"\x00\x01")
        code, _, msgs = closed_with(ws)
        assert code == 1007 and "binary" in msgs[-1]["error"]
        # A client that never says anything: closed after the idle time (3 s here).
        ws = connect(url)
        t = time.perf_counter()
        code, _, msgs = closed_with(ws)
        assert code == 1008 and "no message for 3 s" in msgs[-1]["error"] and 2.5 < time.perf_counter() - t < 20
        # A client that does not read: back-pressure holds the synthesis, then the server closes it; of
        # the long sentence asked for, a small part was made and sent (what the buffers hold).
        ws = connect(url, rcvbuf=4096)
        long = "and then the green bird sat by the old blue bin at nine " * 17
        ws.send(json.dumps({"type": "text", "text": long, "send": ["aam", "landmarks"]}))
        deadline = time.time() + 60
        while not (slow := [e for e in _log(work) if e.get("close") == 1008 and "has not read" in e.get("reason", "")]):
            assert time.time() < deadline, _log(work)[-3:]
            time.sleep(0.5)
        code, _, msgs = closed_with(ws)
        sent = sum(len(m.get("aam", [])) for m in msgs)
        figures["slow_reader_frames_sent"] = slow[-1]["frames"]
        # (its close frame may not reach it: it was not reading when the server let go)
        assert code in (1008, None) and sent <= slow[-1]["frames"] < 0.5 * expected["long"], (code, sent, slow[-1])
        # Ten streams at once, each paced in real time: every frame, in order, none late.
        results, errors = [], []

        def one(i):
            try:
                c = connect(url)
                json.loads(c.recv())
                start_t = time.perf_counter()
                f, e, times = utterance(c, {"type": "text", "text": TEXT, "pace": True})
                rate = ready["rate"]
                late = max(times[k] - (times[0] + k / rate) for k in range(len(times)))
                results.append((len(f), e["frames"], late, times[0] - start_t))
                c.close()
            except Exception as e:  # noqa: BLE001
                errors.append(repr(e))

        threads = [threading.Thread(target=one, args=(i,)) for i in range(10)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        assert not errors and len(results) == 10, errors
        assert all(n == e == len(frames) for n, e, _, _ in results), results
        figures["concurrent_10_max_late_s"] = max(r[2] for r in results)
        figures["concurrent_10_first_frame_ms"] = 1000 * max(r[3] for r in results)
        assert figures["concurrent_10_max_late_s"] < 0.25, results  # within the player's 300 ms prebuffer
        # Over the stream limit (12 here): refused with 1013 while 12 are open.
        held = [connect(url) for _ in range(12)]
        for c in held:
            json.loads(c.recv())
        code, _, msgs = closed_with(connect(url))
        assert code == 1013 and "12 live streams" in msgs[-1]["error"], (code, msgs)
        for c in held:
            c.close()
        time.sleep(0.5)
        figures.update(_browser(url, package, work, recording))
    finally:
        stop(proc)
    closes = [e for e in _log(work) if e.get("path") == "/v1/live"]
    assert {1001, 1007, 1008, 1009, 1013} <= {e["close"] for e in closes}, closes
    gone = [e for e in closes if e["close"] == 1001 and 0 < e["frames"] < 2 * len(frames)]
    assert gone, "the mid-sentence close"
    return figures


def _log(work: Path) -> list[dict]:
    return [json.loads(line) for line in (work / "requests.log").read_text().splitlines() if line.strip()]


def _browser(url: str, package: Path, work: Path, recording: tuple[Path, str] | None) -> dict:
    """The live page in headless Chromium: it loads, draws what the Python renderer draws (PSNR on
    six frames), plays a typed sentence with frames drawn against the audio clock, and stops; with a
    recording, chosen in the page with its transcript typed: aligned, streamed and played."""
    import cv2

    from vsynth.abtest.simulate import browser_available, chromium
    from vsynth.api import Synthesizer

    why = browser_available()
    if why:  # where the setup could not install it (not root): said, and the rest of the package test goes on
        import warnings

        warnings.warn(f"the live page was not checked in a browser: {why}", stacklevel=2)
        return {"browser": why}
    synth = Synthesizer.load(package, "D_stream")
    renderer, background, info = synth._renderer
    driver = chromium(800, 720)
    figures = {}
    try:
        driver.get(f"{url}/live?key={KEY}")
        deadline = time.time() + 60
        while not driver.execute_script("return !!(window.vsynthLive && (vsynthLive.ready || vsynthLive.error))"):
            assert time.time() < deadline, "the live page did not load"
            time.sleep(0.1)
        assert driver.execute_script("return vsynthLive.error") is None
        anim = synth.from_text("Good morning, bin blue at f two now.")
        psnrs = []
        for k in np.linspace(0, len(anim.aam) - 1, 6).astype(int):
            c = anim.aam[k].astype(float)
            data = driver.execute_script("return vsynthDraw(arguments[0])", c.tolist())
            img = cv2.imdecode(np.frombuffer(base64.b64decode(data.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
            ref = renderer.paint(c, np.asarray(info["pose"], float), background)
            mse = ((img.astype(float) - ref) ** 2).mean()
            psnrs.append(10 * np.log10(255**2 / max(mse, 1e-12)))
        figures["browser_psnr_db_min"] = min(psnrs)
        assert min(psnrs) >= 35, psnrs
        # A screenshot of the page, its canvas cut out: what the viewer sees is the renderer's last frame.
        shot = cv2.imdecode(np.frombuffer(driver.get_screenshot_as_png(), np.uint8), cv2.IMREAD_COLOR)
        box = driver.execute_script("const r = document.getElementById('face').getBoundingClientRect(); "
                                    "return [r.left + 1, r.top + 1, window.devicePixelRatio];")  # inside its border
        x, y, ratio = int(box[0]), int(box[1]), box[2]
        assert ratio == 1, ratio
        seen = shot[y : y + ref.shape[0], x : x + ref.shape[1]].astype(float)
        figures["screenshot_psnr_db"] = 10 * np.log10(255**2 / max(((seen - ref) ** 2).mean(), 1e-12))
        assert seen.shape == ref.shape and figures["screenshot_psnr_db"] >= 35, figures
        driver.execute_script("vsynthPlay(arguments[0])", TEXT)
        deadline = time.time() + 60
        while not driver.execute_script("return !!vsynthLive.done"):
            assert time.time() < deadline, driver.execute_script("return vsynthLive.summary")
            time.sleep(0.2)
        s = driver.execute_script("return vsynthLive.summary")
        assert s["error"] is None and s["ended"] and s["drawn"] > 20 and s["frames"] > 100, s
        assert s["offset_ms_max"] <= 40, s
        figures.update({f"page_{k}": v for k, v in s.items() if isinstance(v, (int, float))})
        driver.save_screenshot(str(work / "live.png"))
        assert (work / "live.png").stat().st_size > 10000
        if recording is not None:  # a recording chosen in the page, its transcript typed
            wav, transcript = recording
            driver.find_element("id", "wav").send_keys(str(wav))
            box = driver.find_element("id", "text")
            box.clear()
            box.send_keys(transcript)
            driver.find_element("id", "play").click()
            deadline = time.time() + 60
            while not driver.execute_script("return !!vsynthLive.done"):
                assert time.time() < deadline, driver.execute_script("return vsynthLive.summary")
                time.sleep(0.2)
            r = driver.execute_script("return vsynthLive.summary")
            assert r["error"] is None and r["ended"] and r["drawn"] > 20 and r["offset_ms_max"] <= 40, r
            assert abs(r["frames"] / synth.rate - 3.0) < 0.2, r  # the GRID clip's 3 s
            figures["page_recording_frames"] = r["frames"]
            driver.find_element("id", "wav").clear()
        # Stopped mid-sentence by the page (the client closes its socket).
        driver.execute_script("vsynthPlay(arguments[0])", TEXT)
        time.sleep(1.0)
        driver.find_element("id", "stop").click()
        time.sleep(0.5)
        assert driver.execute_script("return vsynthLive.playing") is False
    finally:
        driver.quit()
    return figures


def check_live_audio(vsynth: str, package: Path, work: Path, samples: np.ndarray, expected: np.ndarray,
                     std: np.ndarray) -> dict:
    """The sound itself over /v1/live (issue 45): a package with a live acoustic model, a recording
    sent in 100 ms audio messages; the frames that come back, contiguous, before the last message
    for all but the look-ahead's, equal the model's offline synthesis of the whole recording
    (``expected``); then a bad message is refused (1007)."""
    proc, url = start(vsynth, package, work, "--live-idle-s", "5")
    figures = {}
    try:
        ws = connect(url)
        ready = json.loads(ws.recv())
        assert ready["type"] == "ready" and ready["audio"]["model"] == "live", ready
        assert ready["audio"]["sample_rate"] == 16000 and ready["audio"]["lookahead_ms"] <= 100
        step = 1600
        chunks = [samples[i : i + step] for i in range(0, len(samples), step)]
        frames, early = [], 0
        for k, c in enumerate(chunks):
            final = k == len(chunks) - 1
            ws.send(json.dumps({"type": "audio", "samples": base64.b64encode(c.astype("<i2").tobytes()).decode(),
                                "final": final, "send": ["aam"]}))
            if final:
                early = len(frames)
                break
            ws.settimeout(0.5)
            try:  # what has come back so far (the stream answers each chunk with the frames it decided)
                while True:
                    msg = json.loads(ws.recv())
                    assert msg["type"] == "frames" and msg["start"] == len(frames), msg
                    frames += msg["aam"]
            except Exception as e:  # noqa: BLE001 (the read timing out: nothing more yet)
                if "timed out" not in str(e).lower():
                    raise
            ws.settimeout(60)
        while True:
            msg = json.loads(ws.recv())
            if msg["type"] == "end":
                break
            assert msg["type"] == "frames" and msg["start"] == len(frames), msg
            frames += msg["aam"]
        got = np.array(frames)
        assert got.shape == expected.shape and np.abs((got - expected) / std).max() < 1e-3, got.shape
        figures["audio_frames_before_final"] = early
        assert early > 0.5 * len(expected), (early, len(expected))  # frames left while the audio came
        ws.send(json.dumps({"type": "audio", "samples": "not base64!"}))
        code, reason, msgs = closed_with(ws)
        assert code == 1007 and "base64" in msgs[-1]["error"], (code, msgs)
    finally:
        stop(proc)
    return figures

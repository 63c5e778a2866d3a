"""Benchmarks of live synthesis (issue 43's goals; figures of record in docs/speed.md):

1. in process, warm, one core (OMP_NUM_THREADS=1, pinned to CPU 0): the first frame after a sentence
   arrives (typed text: front end, duration model, the first arrival units), and the steady-state
   real-time factor per stream of a ~20 s utterance, from text and from phone timings pushed one
   arrival unit at a time;
2. ``vsynth serve`` on loopback: N concurrent streams paced in real time (the live page's way), each
   frame's lateness against its stream's clock; the most streams two cores hold with every frame
   within the page's 300 ms prebuffer;
3. with --browser: the live page in headless Chromium playing a ~20 s sentence: frames drawn per
   second and the audio-mouth offset measured in the page against its audio clock.

  .venv/bin/python tests/bench/live_speed.py exp/package [--streams "1 5 10 20 30"] [--browser [--still x.png]]
"""

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ["OMP_NUM_THREADS"] = "1"

SHORT = "Place the red box by the door, please."
LONG = ("And then the green bird sat by the old blue bin at nine, while the children played in the park "
        "across the road, and nobody noticed that the rain had stopped an hour ago; we walked home slowly, "
        "talking about the summer, the long evenings, and the trip we would take to the sea next year.")


def in_process(package: str) -> dict:
    import numpy as np

    from vsynth.api import Synthesizer, arrival_units

    os.sched_setaffinity(0, {0})
    s = Synthesizer.load(package, "D_stream")
    for _ in s.stream_text(SHORT):
        pass
    out = {}
    for name, text in (("short", SHORT), ("long", LONG)):
        firsts, totals, frames = [], [], 0
        for _ in range(5):
            t = time.perf_counter()
            first, n = None, 0
            for f in s.stream_text(text):
                if len(f) and first is None:
                    first = time.perf_counter() - t
                n += len(f)
            totals.append(time.perf_counter() - t)
            firsts.append(first)
            frames = n
        dur = frames / s.rate
        out[name] = {"seconds": round(dur, 2), "first_frame_ms": round(1000 * float(np.median(firsts)), 1),
                     "rtf": round(float(np.median(totals)) / dur, 4)}
    # phone timings pushed a unit at a time (what a live aligner or TTS would give)
    anim = s.from_text(LONG)
    units = arrival_units(anim.phones, anim.words)
    times = []
    for _ in range(5):
        st = s.stream("bench")
        t = time.perf_counter()
        got = [st.push(p, w) for p, w in units]
        got.append(st.finish())
        times.append(time.perf_counter() - t)
        assert sum(len(g) for g in got) == len(anim.aam)
    out["phones"] = {"seconds": round(len(anim.aam) / s.rate, 2), "rtf": round(float(np.median(times)) /
                                                                               (len(anim.aam) / s.rate), 4),
                     "units": len(units)}
    os.sched_setaffinity(0, set(range(os.cpu_count())))
    return out


def serve(package: str):
    proc = subprocess.Popen([sys.executable, "-m", "vsynth.cli", "serve", "--model", package, "--port", "0",
                             "--live-streams", "64"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in proc.stdout:
        if "listening on " in line:
            return proc, line.rsplit("listening on ", 1)[1].strip()
    raise SystemExit("vsynth serve did not start")


def concurrent(url: str, n: int) -> dict:
    from websocket import create_connection

    lates, firsts, errors = [], [], []

    def one():
        try:
            ws = create_connection(url.replace("http", "ws") + "/v1/live", timeout=120)
            rate = json.loads(ws.recv())["rate"]
            t0 = time.perf_counter()
            ws.send(json.dumps({"type": "text", "text": LONG, "pace": True}))
            start, late = None, 0.0
            while True:
                m = json.loads(ws.recv())
                if m["type"] != "frames":
                    break
                now = time.perf_counter()
                if start is None:
                    start = now
                    firsts.append(now - t0)
                late = max(late, now - (start + m["start"] / rate))
            lates.append(late)
            ws.close()
        except Exception as e:  # noqa: BLE001
            errors.append(repr(e))

    threads = [threading.Thread(target=one) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return {"streams": n, "errors": len(errors), "max_late_s": round(max(lates), 3) if lates else None,
            "first_frame_ms_max": round(1000 * max(firsts), 1) if firsts else None}


def browser(url: str, package: str, still: str | None) -> dict:
    """The page's drawing against the Python renderer's (PSNR over the frame and over the painted
    region, on 8 frames of a sentence), then a ~20 s sentence played: its summary."""
    import base64

    import cv2
    import numpy as np

    from vsynth.abtest.simulate import chromium
    from vsynth.api import Synthesizer

    synth = Synthesizer.load(package, "D_stream")
    renderer, background, info = synth._renderer
    d = chromium(800, 720)
    try:
        d.get(url + "/live")
        while not d.execute_script("return !!(window.vsynthLive && vsynthLive.ready)"):
            time.sleep(0.1)
        anim = synth.from_text(SHORT)
        psnr, region = [], []
        for k in np.linspace(0, len(anim.aam) - 1, 8).astype(int):
            c = anim.aam[k].astype(float)
            data = d.execute_script("return vsynthDraw(arguments[0])", c.tolist())
            img = cv2.imdecode(np.frombuffer(base64.b64decode(data.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
            ref = renderer.paint(c, np.asarray(info["pose"], float), background)
            diff = img.astype(float) - ref
            psnr.append(10 * np.log10(255**2 / max((diff**2).mean(), 1e-12)))
            ys, xs = np.nonzero(np.abs(ref.astype(int) - background.astype(int)).sum(2) > 0)
            box = diff[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]
            region.append(10 * np.log10(255**2 / max((box**2).mean(), 1e-12)))
        d.execute_script("vsynthPlay(arguments[0])", LONG)
        time.sleep(3)
        if still:
            d.save_screenshot(still)
        while not d.execute_script("return !!vsynthLive.done"):
            time.sleep(0.5)
        out = d.execute_script("return vsynthLive.summary")
        out.update({"psnr_db_min": round(min(psnr), 1), "psnr_db_mean": round(float(np.mean(psnr)), 1),
                    "region_psnr_db_min": round(min(region), 1)})
        return out
    finally:
        d.quit()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("package")
    ap.add_argument("--streams", default="1 5 10 20 30")
    ap.add_argument("--browser", action="store_true")
    ap.add_argument("--still", help="with --browser: a screenshot of the page while it plays")
    args = ap.parse_args()
    result = {"in_process_one_core": in_process(args.package)}
    print(json.dumps(result, indent=1), flush=True)
    proc, url = serve(args.package)
    try:
        result["concurrent"] = [concurrent(url, int(n)) for n in args.streams.split()]
        for r in result["concurrent"]:
            print(json.dumps(r), flush=True)
        if args.browser:
            result["browser"] = browser(url, args.package, args.still)
            print(json.dumps(result["browser"]), flush=True)
    finally:
        proc.terminate()
        proc.wait()
    Path("live_speed.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

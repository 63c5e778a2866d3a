"""Benchmark of x264's settings on the package's own videos: encoding time a frame on one core, the
decoded frames' PSNR and SSIM against the rendered ones, and the files' size, for the settings
``write_video`` uses and the alternatives measured beside them (docs/speed.md, "The encoder's
settings"). Each setting encodes the same frames, by turns, ``--repeat`` times (the median counts).

  taskset -c 0 .venv/bin/python tests/bench/x264_settings.py exp/package [--repeat 4] [--still]

``--still``: the frames without the speaker's head motion and blinks (the A/B test's videos).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

SENTENCES = ["bin blue at f two now", "lay green by z nine again", "place red in a one soon",
             "set white with p six please", "bin red at g three again", "lay blue by k seven now",
             "place white in u four soon", "set green with b five now"]
SETTINGS = {  # name -> x264-params on top of preset veryfast, CRF 18
    "veryfast (before)": "mbtree=0",
    "veryfast, partitions=none:b-adapt=0 (write_video's)": "mbtree=0:partitions=none:b-adapt=0",
    "+ me=dia": "mbtree=0:partitions=none:b-adapt=0:me=dia",
    "+ bframes=2": "mbtree=0:partitions=none:b-adapt=0:bframes=2",
    "+ aq-mode=0": "mbtree=0:partitions=none:b-adapt=0:aq-mode=0",
}


def encode(frames, params: str, path: Path) -> float:
    """Seconds of CPU that ``write_video`` takes to encode ``frames`` (BGR) to ``path`` at CRF 18 with
    x264's ``params``."""
    from vsynth.aam.render import write_video

    t = time.process_time()
    write_video(path, frames, 25, x264_params=params)
    return time.process_time() - t


def quality(frames, path: Path) -> tuple[float, float]:
    """Mean PSNR (BGR) and SSIM (luma, every 5th frame) of the decoded video against ``frames``."""
    import av
    import cv2
    import numpy as np
    from skimage.metrics import structural_similarity

    psnr, ssim = [], []
    with av.open(str(path)) as c:
        for k, fr in enumerate(c.decode(video=0)):
            d = fr.to_ndarray(format="bgr24")
            psnr.append(cv2.PSNR(d, frames[k]))
            if k % 5 == 0:
                grey = [cv2.cvtColor(x, cv2.COLOR_BGR2GRAY) for x in (d, frames[k])]
                ssim.append(structural_similarity(*grey))
    return float(np.mean(psnr)), float(np.mean(ssim))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("package")
    ap.add_argument("--repeat", type=int, default=4)
    ap.add_argument("--still", action="store_true", help="no head motion or blinks")
    args = ap.parse_args()
    from vsynth.api import Synthesizer

    synth = Synthesizer.load(args.package)
    clips = [list(synth.from_text(s, f"x{i}").frames(25, not args.still)) for i, s in enumerate(SENTENCES)]
    n = sum(map(len, clips))
    out = Path(tempfile.mkdtemp(prefix="vsynth-x264-"))
    times = {name: [] for name in SETTINGS}
    for _ in range(args.repeat):
        for name, params in SETTINGS.items():
            times[name].append(sum(encode(c, params, out / "v.mp4") for c in clips))
    print(f"{n} frames of {len(clips)} sentences ({'still heads' if args.still else 'head motion and blinks'}), "
          f"one core, CRF 18, median of {args.repeat}")
    print("| x264 settings | encoding a frame | PSNR | SSIM | size |\n|---|---|---|---|---|")
    for name, params in SETTINGS.items():
        scores, size = [], 0
        for k, c in enumerate(clips):
            encode(c, params, out / f"{k}.mp4")
            scores.append(quality(c, out / f"{k}.mp4"))
            size += (out / f"{k}.mp4").stat().st_size
        psnr = statistics.mean(s[0] for s in scores)
        ssim = statistics.mean(s[1] for s in scores)
        per_frame = statistics.median(times[name]) / n * 1000
        print(f"| {name} | {per_frame:.2f} ms | {psnr:.2f} dB | {ssim:.4f} | {size / 1e3:.0f} kB |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

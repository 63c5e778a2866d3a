"""Benchmark (not a test): AAM fitting speed per core, with and without video decoding, side by
side with dlib's per-frame landmarking, in one run.
  OMP_NUM_THREADS=1 python tests/bench/aam_speed.py exp/aam/model/aam.npz data/test/video.scp [num_videos]
"""

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from vsynth.aam.detect import _dlib_models, landmarks68, to34  # noqa: E402
from vsynth.aam.fit import Fitter  # noqa: E402
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.track import track_frames  # noqa: E402
from vsynth.media import read_video  # noqa: E402
from vsynth.utils.fileio import read_table  # noqa: E402


def main() -> None:
    cv2.setNumThreads(1)
    model = AAM.load(sys.argv[1])
    videos = read_table(sys.argv[2])[: int(sys.argv[3]) if len(sys.argv) > 3 else 10]
    fitter = Fitter(model)
    _dlib_models()
    t_decode = t_fit = t_track = t_dlib = 0.0
    n = iters = 0
    for _, path in videos:
        t0 = time.perf_counter()
        frames = read_video(path)
        greys = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
        t_decode += time.perf_counter() - t0
        start = None
        for f in frames:
            pts = landmarks68(f)
            if pts is not None:
                start = to34(pts)
                break
        shape = start
        t0 = time.perf_counter()
        for g in greys:
            r = fitter.fit(g, shape)
            if np.isfinite(r.error):
                shape = r.shape
            iters += r.iterations
        t_fit += time.perf_counter() - t0
        t0 = time.perf_counter()
        track_frames(frames, model, fitter, path)
        t_track += time.perf_counter() - t0
        t0 = time.perf_counter()
        for f in frames:
            landmarks68(f)
        t_dlib += time.perf_counter() - t0
        n += len(frames)
    print(
        f"{n} frames of {len(videos)} videos, one core, texture {model.warp.num_pixels} pixels, "
        f"{fitter.num_params} warp parameters, {iters / n:.1f} iterations per frame"
    )
    print("| method | frames/s |")
    print("|---|---|")
    print(f"| AAM fit only (from the previous frame) | {n / t_fit:.0f} |")
    print(f"| AAM fit + decoding | {n / (t_fit + t_decode):.0f} |")
    print(f"| AAM tracking (fit, re-initialisation, texture, AAM vector) | {n / t_track:.0f} |")
    print(f"| AAM tracking + decoding | {n / (t_track + t_decode):.0f} |")
    print(f"| dlib detection + 68-point landmarks per frame | {n / t_dlib:.0f} |")
    print(f"| dlib + decoding | {n / (t_dlib + t_decode):.0f} |")
    print(f"| decoding alone | {n / t_decode:.0f} |")


if __name__ == "__main__":
    main()

"""Benchmark (not a test): AAM fitting and tracking speed per core, with and without video decoding,
side by side with dlib's per-frame landmarking, in one run, with the accuracy of each against dlib's
points on the same frames (mean point-to-point error in % of the inter-ocular distance).
  OMP_NUM_THREADS=1 python tests/bench/aam_speed.py [--config conf/aam.yaml] [--profile 15]
      exp/aam/model/aam.npz data/test/video.scp [num_videos]
The fitter takes the config's max_iterations and tolerance, as stage 3 does. --profile N prints the
N functions that take the most time (cProfile, their own time) in decoding + tracking.
tests/bench/before_after.sh runs it on an earlier revision's code and this one's, in one run.
"""

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from vsynth.aam.config import load_aam_config  # noqa: E402
from vsynth.aam.detect import _dlib_models, inter_ocular, landmarks68, to34  # noqa: E402
from vsynth.aam.fit import Fitter  # noqa: E402
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.track import track_frames  # noqa: E402
from vsynth.media import read_video  # noqa: E402
from vsynth.utils.fileio import read_table  # noqa: E402


def error_iod(shapes, dlib) -> list[float]:
    """Per frame with a dlib face: the mean distance of the 34 points to dlib's, / dlib's IOD."""
    pairs = [(s, d) for s, d in zip(shapes, dlib) if d is not None]
    return [float(np.linalg.norm(s - to34(d), axis=1).mean() / inter_ocular(d)) for s, d in pairs]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="conf/aam.yaml")
    ap.add_argument("--profile", type=int, default=0)
    ap.add_argument("model")
    ap.add_argument("video_scp")
    ap.add_argument("num_videos", type=int, nargs="?", default=10)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    config = load_aam_config(args.config)
    model = AAM.load(args.model)
    videos = read_table(args.video_scp)[: args.num_videos]
    fitter = Fitter(model, config.max_iterations, config.tolerance)
    _dlib_models()
    t_decode = t_fit = t_track = t_dlib = 0.0
    n = iters = 0
    fit_err, track_err = [], []
    profiler = None
    if args.profile:
        import cProfile

        profiler = cProfile.Profile()
    # One fit before any timing: the first call of a compiled kernel (numba loading its cache, 0.3 s)
    # is not a per-frame cost.
    warm = read_video(videos[0][1])
    marks = next(m for m in map(landmarks68, warm) if m is not None)
    fitter.fit(cv2.cvtColor(warm[0], cv2.COLOR_BGR2GRAY), to34(marks))
    for _, path in videos:
        t0 = time.perf_counter()
        frames = read_video(path)
        greys = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
        t_decode += time.perf_counter() - t0
        t0 = time.perf_counter()
        dlib = [landmarks68(f) for f in frames]
        t_dlib += time.perf_counter() - t0
        start = next(to34(d) for d in dlib if d is not None)
        shape, shapes = start, []
        t0 = time.perf_counter()
        for g in greys:
            r = fitter.fit(g, shape)
            if np.isfinite(r.error):
                shape = r.shape
            iters += r.iterations
            shapes.append(r.shape)
        t_fit += time.perf_counter() - t0
        fit_err += error_iod(shapes, dlib)
        t0 = time.perf_counter()
        track = track_frames(frames, model, fitter, path)
        t_track += time.perf_counter() - t0
        track_err += error_iod(track.landmarks, dlib)
        if profiler is not None:  # decoding and tracking once more, under the profiler
            profiler.enable()
            track_frames(read_video(path), model, fitter, path)
            profiler.disable()
        n += len(frames)
    print(
        f"{n} frames of {len(videos)} videos, one core, texture {model.warp.num_pixels} pixels, "
        f"{fitter.num_params} warp parameters, {iters / n:.1f} iterations per frame "
        f"(max_iterations {config.max_iterations}, tolerance {config.tolerance} px)"
    )
    print("| method | frames/s | error against dlib (% IOD) |")
    print("|---|---|---|")
    print(f"| AAM fit only (from the previous frame) | {n / t_fit:.0f} | {100 * np.mean(fit_err):.3f} |")
    print(f"| AAM fit + decoding | {n / (t_fit + t_decode):.0f} | |")
    print(
        f"| AAM tracking (fit, re-initialisation, texture, AAM vector) | {n / t_track:.0f} | "
        f"{100 * np.mean(track_err):.3f} |"
    )
    print(f"| AAM tracking + decoding | {n / (t_track + t_decode):.0f} | |")
    print(f"| dlib detection + 68-point landmarks per frame | {n / t_dlib:.0f} | 0 (the reference) |")
    print(f"| dlib + decoding | {n / (t_dlib + t_decode):.0f} | |")
    print(f"| decoding alone | {n / t_decode:.0f} | |")
    if profiler is not None:
        import io
        import pstats

        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(args.profile)
        body = out.getvalue()
        print("\nprofile of decoding + tracking (own time):")
        print(body[body.index("ncalls") :].rstrip())


if __name__ == "__main__":
    main()

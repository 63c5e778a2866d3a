"""Benchmark of the exports (issue 44's goal: a 20 s utterance at 60 fps in <= 0.5 s each; figures
of record in docs/speed.md): typed text of about 20 s animated once by a model package, then each
format written from the animation (vsynth.api.Animation.export: the track at 60 fps, its ARKit and
OpenXR weights and Rhubarb cues, then the file) --repeats times, in process, one BLAS thread, the
median time of each. The first call of each format is a warm-up (imports).

  .venv/bin/python tests/bench/export_speed.py exp/package [--fps 60] [--repeats 5] [--json out.json]
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ["OMP_NUM_THREADS"] = "1"

TEXT = ("And then the green bird sat by the old blue bin at nine, while the children played in the park "
        "across the road, and nobody noticed that the rain had stopped an hour ago; we walked home slowly, "
        "talking about the summer, the long evenings, and the trip we would take to the sea next year "
        "with all our friends.")
FILES = {"openxr": "x.openxr.json", "arkit": "x.csv", "gltf": "x.glb", "moho": "x.dat", "papagayo": "x.pg2",
         "rhubarb": "x.rhubarb.json", "rhubarb-tsv": "x.tsv", "json": "x.json"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("package")
    parser.add_argument("--fps", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    from vsynth.api import Synthesizer

    anim = Synthesizer.load(args.package).from_text(TEXT, "bench")
    out = {"duration_s": anim.duration, "fps": args.fps, "frames": int(anim.duration * args.fps) + 1,
           "repeats": args.repeats, "seconds": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, name in FILES.items():
            path = Path(tmp) / name
            anim.export(path, fmt, args.fps)  # warm-up
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                anim.export(path, fmt, args.fps)
                times.append(time.perf_counter() - t)
            out["seconds"][fmt] = statistics.median(times)
            print(f"export_speed: {fmt:12s} {out['seconds'][fmt]:.3f} s ({path.stat().st_size / 1e3:.0f} kB) for "
                  f"{anim.duration:.1f} s at {args.fps:g} fps", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of a model package through the Python API and the command (issue 42's goals):

- package size, and load time (every file's hash checked);
- warm, on one core: text -> AAM trajectory; text -> landmarks + visemes JSON (30 fps); text -> mp4 at
  25 fps (the real-time factor: seconds of work per second of video);
- the command, cold: ``vsynth say "<sentence>" -o out.mp4`` from process start to exit.

  taskset -c 0 .venv/bin/python tests/bench/api_speed.py exp/package [--text data/test/text] [--repeat 5]
      [--system PHDV_matched]

Sentences: the first 10 of a Kaldi text file (``<utt> <words>``; default: GRID-style commands).
Prints a markdown table; the figures of record are in docs/speed.md.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

SENTENCES = [
    "bin blue at f two now", "lay green by z nine again", "place red in a one soon", "set white with p six please",
    "bin red at g three again", "lay blue by k seven now", "place white in u four soon", "set green with b five now",
    "bin white at t eight please", "lay red by q zero again",
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("package")
    ap.add_argument("--text", help="a Kaldi text file: its first 10 sentences")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="write the figures here too")
    ap.add_argument("--system", help="one of the package's systems (default: its default)")
    args = ap.parse_args()
    sentences = SENTENCES
    if args.text:
        sentences = [line.split(maxsplit=1)[1] for line in Path(args.text).read_text().splitlines()[:10]]
    pkg = Path(args.package)
    size = sum(p.stat().st_size for p in pkg.rglob("*") if p.is_file())
    t0 = time.perf_counter()
    from vsynth.api import Synthesizer

    synth = Synthesizer.load(pkg, args.system)
    load_s = time.perf_counter() - t0
    out = Path(tempfile.mkdtemp(prefix="vsynth-bench-"))
    # warm-up: every model loaded, the renderer's kernels compiled or read from numba's cache
    synth.from_text(sentences[0]).render(out / "warm.mp4", fps=25)
    traj, js, mp4, secs = [], [], [], []
    for _ in range(args.repeat):
        for k, s in enumerate(sentences):
            t = time.perf_counter()
            a = synth.from_text(s, f"b{k}")
            traj.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = synth.from_text(s, f"b{k}")
            json.dumps(b.to_dict(fps=30))
            js.append(time.perf_counter() - t)
            t = time.perf_counter()
            c = synth.from_text(s, f"b{k}")
            c.render(out / f"b{k}.mp4", fps=25)
            mp4.append((time.perf_counter() - t) / c.duration)
            secs.append(a.duration)
    cold = []
    vsynth = str(Path(sys.executable).with_name("vsynth"))
    for k in range(args.repeat):
        t = time.perf_counter()
        cmd = [vsynth, "say", sentences[k % len(sentences)], "-o", str(out / f"cold{k}.mp4"), "--model", str(pkg)]
        cmd += ["--system", args.system] if args.system else []
        subprocess.run(cmd, check=True, capture_output=True)
        cold.append(time.perf_counter() - t)
    med = statistics.median
    figures = {
        "package_mb": round(size / 1e6, 1),
        "load_s": round(load_s, 3),
        "sentence_s": round(med(secs), 2),
        "trajectory_ms": round(1000 * med(traj), 1),
        "json_ms": round(1000 * med(js), 1),
        "mp4_rtf": round(med(mp4), 4),
        "cold_command_s": round(med(cold), 2),
        "system": synth.system,
        "cores": len(os.sched_getaffinity(0)),
    }
    print(f"| package | {figures['package_mb']} MB, loaded (hashes checked) in {figures['load_s']} s |")
    print(f"| sentences | {len(sentences)} x {args.repeat}, median {figures['sentence_s']} s, system {synth.system}, "
          f"{figures['cores']} core(s) |")
    print(f"| text -> AAM trajectory | {figures['trajectory_ms']} ms (goal 30) |")
    print(f"| text -> landmarks + visemes JSON, 30 fps | {figures['json_ms']} ms (goal 40) |")
    print(f"| text -> mp4, 25 fps | real-time factor {figures['mp4_rtf']} (goal 0.06) |")
    print(f"| vsynth say, cold, one sentence -> mp4 | {figures['cold_command_s']} s (goal 2) |")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

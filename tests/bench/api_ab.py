"""Paired benchmark of the API's text -> mp4 at two revisions of the code, in one process, by turns
(this machine's speed drifts by 1.5x within an hour, so runs of two processes minutes apart compare
the hours more than the code). The older revision's ``src/vsynth`` is taken out of git into a
temporary folder as the package ``vsynth_old`` (its imports rewritten); both load the same model
package, and each sentence is synthesised and rendered by one and then the other, in alternating
order. Prints each revision's real-time factor (median, mean, best) and the paired difference.

  taskset -c 0 .venv/bin/python tests/bench/api_ab.py exp/package HEAD [--rounds 4] [--system NAME]
      [--trajectory] [--old-package DIR]

``--trajectory``: time text -> AAM trajectory only (ms), and give the largest difference between the
two revisions' trajectories. ``--old-package``: a package of the older revision's format for
it. Run from the repository root (the working tree is the newer revision).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SENTENCES = [
    "bin blue at f two now", "lay green by z nine again", "place red in a one soon", "set white with p six please",
    "bin red at g three again", "lay blue by k seven now", "place white in u four soon", "set green with b five now",
    "bin white at t eight please", "lay red by q zero again",
]


def old_package(rev: str) -> Path:
    """``src/vsynth`` at ``rev`` as the importable package ``vsynth_old`` in a temporary folder."""
    where = Path(tempfile.mkdtemp(prefix="vsynth-ab-"))
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src/vsynth"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=tar, check=True)
    pkg = where / "vsynth_old"
    (where / "src/vsynth").rename(pkg)
    for f in pkg.rglob("*.py"):
        text = f.read_text()
        text = re.sub(r"\bfrom vsynth(\.| import)", r"from vsynth_old\1", text)
        f.write_text(re.sub(r"\bimport vsynth\b", "import vsynth_old", text))
    return where


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("package")
    ap.add_argument("rev", help="the older revision (git)")
    ap.add_argument("--old-package", help="the package the older revision loads (default: the same)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--system", help="one of the package's systems (default: its default)")
    ap.add_argument("--trajectory", action="store_true", help="text -> AAM trajectory only")
    args = ap.parse_args()
    old = old_package(args.rev)
    sys.path[:0] = [str(ROOT / "src"), str(old)]
    from vsynth_old.api import Synthesizer as Old

    from vsynth.api import Synthesizer as New

    synth = {args.rev: Old.load(args.old_package or args.package, args.system),
             "working tree": New.load(args.package, args.system)}
    out = Path(tempfile.mkdtemp(prefix="vsynth-ab-out-"))
    for k, s in enumerate(synth.values()):  # warm-up: models loaded, kernels compiled or read from numba's cache
        s.from_text(SENTENCES[0]).render(out / f"warm{k}.mp4", fps=25)
    names = list(synth)
    res = {n: [] for n in names}
    diff = 0.0
    for r in range(args.rounds):
        for i, sentence in enumerate(SENTENCES):
            aam = {}
            for n in names if (r + i) % 2 == 0 else names[::-1]:
                t = time.perf_counter()
                a = synth[n].from_text(sentence, f"b{i}")
                if not args.trajectory:
                    a.render(out / f"{i}.mp4", fps=25)
                res[n].append(time.perf_counter() - t if args.trajectory else (time.perf_counter() - t) / a.duration)
                aam[n] = a.aam
            diff = max(diff, float(np.abs(aam[names[0]] - aam[names[1]]).max()))
    what = "text -> AAM trajectory (ms)" if args.trajectory else "text -> mp4 at 25 fps, real-time factor"
    scale = 1000.0 if args.trajectory else 1.0
    cores = len(os.sched_getaffinity(0))
    print(f"{len(SENTENCES)} sentences x {args.rounds} rounds, by turns, {cores} core(s): {what}")
    print("| revision | median | mean | best |\n|---|---|---|---|")
    for n in names:
        a = scale * np.array(res[n])
        print(f"| {n} | {np.median(a):.4g} | {a.mean():.4g} | {a.min():.4g} |")
    d = scale * (np.array(res[names[1]]) - np.array(res[names[0]]))
    print(f"paired (working tree - {args.rev}): median {np.median(d):+.4g}, mean {d.mean():+.4g}; "
          f"the working tree faster in {(d < 0).sum()} of {len(d)}")
    print(f"largest difference between the two revisions' trajectories: {diff:.3g}")
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(old, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

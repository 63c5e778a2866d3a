"""Benchmark (not a test): the machine's own ceiling on any two-job speed-up. The same single-threaded,
CPU-bound work (float32 matrix products) runs alone on core 0, then twice at once on cores 0 and 1;
the per-core efficiency is the time alone over the slower of the two. A stage's --nj 2 speed-up
cannot beat twice that (two vCPUs of a VM may share a physical core, its caches or its clock).
  python tests/bench/two_cores.py [--repeats 3] [--products 6000]
"""

import argparse
import os
import subprocess
import sys

WORK = (
    "import time, numpy as np\n"
    "a = np.random.default_rng(0).random((300, 300), dtype=np.float32)\n"
    "t = time.perf_counter()\n"
    "for _ in range({n}): a @ a\n"
    "print(time.perf_counter() - t)\n"
)


def timed(cores: list[int], products: int) -> list[float]:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    code = WORK.format(n=products)
    cmd = [sys.executable, "-c", code]
    procs = [
        subprocess.Popen(["taskset", "-c", str(c), *cmd], stdout=subprocess.PIPE, env=env, text=True) for c in cores
    ]
    return [float(p.communicate()[0]) for p in procs]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--products", type=int, default=6000)
    args = ap.parse_args()
    if (os.cpu_count() or 1) < 2:
        sys.exit("two_cores: this machine has one core")
    print("| run | alone, s | two at once, s | per-core efficiency | two-job speed-up at most |")
    print("|---|---|---|---|---|")
    for r in range(1, args.repeats + 1):
        (alone,) = timed([0], args.products)
        both = timed([0, 1], args.products)
        eff = alone / max(both)
        print(f"| {r} | {alone:.2f} | {both[0]:.2f}, {both[1]:.2f} | {eff:.2f} | {2 * eff:.2f}x |")


if __name__ == "__main__":
    main()

"""A training run for tests/test_ddp.py: one process (train_once(world=None)), or under torchrun
(``python -m torch.distributed.run --nproc-per-node 2 ddp_worker.py <out> [--resume]
[--die-after-epoch K]``), on the same planted problem and settings."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

import numpy as np

from vsynth.dnn.data import FrameSet
from vsynth.dnn.train import DnnConfig, train
from vsynth.features.frames import AHEAD_NAMES, NUMERIC_NAMES, Compact, active_indices, dimension, expand

GROUPS = ["ph_window", "ph_context", "ph_acoustic", "ph_position", "syl_ph", "word"]
WINDOW = 16  # frames each side at 100 fps
# A global batch of 37 does not split evenly in two, and 1000 frames leave a last batch of 1: the
# shares differ in size and one of them is empty.
CONFIG = dict(
    hidden_layers=2, hidden_units=16, dropout=0.3, learning_rate=0.05, momentum=0.9, batch_size=37,
    max_epochs=4, patience=10, min_delta=0.0, seed=3, threads=1,
)


def frame_sets() -> tuple[FrameSet, FrameSet, np.ndarray]:
    rng = np.random.default_rng(7)
    w = rng.normal(0, 0.3, (dimension(GROUPS, 0, WINDOW), 4))

    def one(n):
        ids = np.zeros((n, 12), np.int32)
        ids[:, 0] = np.repeat(rng.integers(0, 41, n // 5 + 1), 5)[:n]
        ids[:, 1:6] = rng.integers(0, 41, (n, 5))
        nums = rng.normal(size=(n, len(NUMERIC_NAMES) - len(AHEAD_NAMES)))  # the columns a feature group reads
        c = Compact(ids, np.hstack([nums, np.zeros((n, len(AHEAD_NAMES)))]).astype(np.float32))
        act, dense, pos = active_indices(c, GROUPS, 0, WINDOW)
        y = np.tanh(expand(c, GROUPS, 0, WINDOW) @ w).astype(np.float32)
        return FrameSet(["u"], np.array([0, n]), act, dense, y, dimension(GROUPS, 0, WINDOW), WINDOW), pos

    tr, pos = one(1000)
    dev, _ = one(300)
    return tr, dev, pos


def train_once(out: Path, world, resume: bool = False, die_after: int = 0) -> dict:
    tr, dev, pos = frame_sets()
    if die_after and (world is None or world.rank == 0):
        from vsynth.dnn import train as train_mod

        real = train_mod._save

        def save(state, path):
            real(state, path)
            if path.name == f"epoch-{die_after}.pt":
                os.kill(os.getpid(), signal.SIGKILL)  # killed right after the epoch's checkpoint

        train_mod._save = save
    return train(DnnConfig(**CONFIG), tr, dev, pos, out, resume=resume, log=print, world=world)


def main() -> int:
    from vsynth.dnn.distributed import init_from_env, leave, shutdown

    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--die-after-epoch", type=int, default=0)
    args = parser.parse_args()
    world = init_from_env()
    finished = False
    try:
        train_once(Path(args.out), world, args.resume, args.die_after_epoch)
        finished = True
    finally:
        shutdown(finished)
    return leave(0, world)


if __name__ == "__main__":
    sys.exit(main())

"""Data-parallel training of stage 8 (issue 15): torchrun with 2 CPU processes (gloo) learns the
network that one process learns with the same global batch, resumes after a kill, and runs from
steps/train_dnn.sh --num-procs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from conftest import ROOT, link_recipe, run

from vsynth.dnn.distributed import World
from vsynth.features.frames import NUMERIC_NAMES
from vsynth.features.outputs import with_deltas
from vsynth.utils.kaldi_io import write_ark

WORKER = Path(__file__).with_name("ddp_worker.py")
# Two processes sum two halves' gradients where one process sums the whole batch's, and add the
# losses in another order: rounding, which four epochs of SGD on this problem keep below 1e-5
# (relative; measured 7e-8). A wrong dropout mask, sparse step or loss scale moves the losses by
# 1e-2 or more.
TOLERANCE = 1e-5


def _torchrun(args: list[str], tmp: Path, check: bool = True):
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--monitor-interval", "0.2"]
    cmd += ["--nnodes", "1", "--nproc-per-node", "2"]
    return run([*cmd, str(WORKER), *args], tmp, check=check, env={"OMP_NUM_THREADS": "1"})


def test_shares_of_a_global_batch_cover_it_in_order():
    for size in (1, 2, 3, 4):
        for n in (0, 1, 2, 5, 32, 100, 101):
            bounds = [World(r, size).bounds(n) for r in range(size)]
            assert bounds[0][0] == 0 and bounds[-1][1] == n
            assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:]))
            sizes = [hi - lo for lo, hi in bounds]
            assert max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)
            assert [len(x) for x in np.array_split(np.arange(n), size)] == sizes


def test_two_processes_learn_what_one_learns_and_resume_after_a_kill(tmp_path):
    """2 processes against 1 with the same global batch (37, so the shares differ, and the last
    batch of 1 leaves one share empty), dropout on; then a 2-process run killed right after its
    second epoch's checkpoint resumes to the uninterrupted 2-process run, bit for bit."""
    sys.path.insert(0, str(WORKER.parent))
    import ddp_worker

    assert ddp_worker.CONFIG["dropout"] > 0  # the masks must be the global batch's
    one, two, killed = tmp_path / "one", tmp_path / "two", tmp_path / "killed"
    ref = ddp_worker.train_once(one, world=None)
    _torchrun([str(two)], tmp_path)
    h_two = json.loads((two / "history.json").read_text())
    assert len(h_two["dev"]) == len(ref["dev"]) == 4
    for key in ("train", "dev"):
        gap = np.abs(np.array(h_two[key]) - np.array(ref[key])) / np.array(ref[key])
        assert gap.max() < TOLERANCE, (key, h_two[key], ref[key])
    assert ref["dev"][-1] < 0.7 * ref["dev"][0]  # it learns
    a = torch.load(one / "epoch-4.pt", weights_only=False)["model"]
    b = torch.load(two / "epoch-4.pt", weights_only=False)["model"]
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), rtol=1e-4, atol=1e-5), k
    # Killed after epoch 2 (process 0 dies; torchrun stops the other), then resumed.
    died = _torchrun([str(killed), "--die-after-epoch", "2"], tmp_path, check=False)
    assert died.returncode != 0
    assert (killed / "epoch-2.pt").is_file() and not (killed / "epoch-3.pt").exists()
    again = _torchrun([str(killed), "--resume"], tmp_path)
    assert "resuming from" in again.stdout and "(epoch 2)" in again.stdout, again.stdout
    h_killed = json.loads((killed / "history.json").read_text())
    assert h_two["train"] == h_killed["train"] and h_two["dev"] == h_killed["dev"]
    a = torch.load(two / "best.pt", weights_only=False)
    b = torch.load(killed / "best.pt", weights_only=False)
    assert a["epoch"] == b["epoch"] and all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])


def _fake_dump(dump: Path, rng: np.random.Generator) -> None:
    """dump/{train,dev} of stage 7's layout: random phone sequences whose AAM-like outputs depend on
    the phone, then the training statistics."""
    table = rng.normal(0, 1, (41, 10))
    for name, count in (("train", 8), ("dev", 3)):
        ids, nums, outs = [], [], []
        for u in range(count):
            n = int(rng.integers(150, 250))
            ph = np.repeat(rng.integers(0, 41, n // 8 + 1), 8)[:n]
            c = np.zeros((n, 12), np.float32)
            c[:, 0] = ph
            for j, off in enumerate((-2, -1, 0, 1, 2)):
                c[:, 1 + j] = np.roll(ph, -8 * off)
            y = table[ph] + 0.1 * rng.normal(size=(n, 10))
            utt = f"spk-{name}{u:02d}"
            ids.append((utt, c))
            nums.append((utt, rng.normal(size=(n, len(NUMERIC_NAMES))).astype(np.float32)))
            outs.append((utt, with_deltas(y).astype(np.float32)))
        (dump / name).mkdir(parents=True)
        for stem, items in (("ids", ids), ("numerics", nums), ("outputs", outs)):
            write_ark(dump / name / stem, items)
        (dump / name / "frame_rate").write_text("100\n")


def test_stage_8_step_trains_with_two_processes(tmp_path):
    """steps/train_dnn.sh --num-procs 2: torchrun from the step, the log says how the batch is
    split, the model and its marker are written, and a rerun does nothing."""
    recipe = link_recipe(tmp_path / "recipe")
    _fake_dump(recipe / "dump", np.random.default_rng(0))
    run([sys.executable, "-m", "vsynth.bin.dump_features", "stats", "dump/train", "dump/stats.npz"], recipe)
    conf = recipe / "ddp.yaml"
    conf.write_text(f"base: {ROOT}/tests/data/dnn_tiny.yaml\nbatch_size: 50\nmax_epochs: 2\ndropout: 0.2\n")
    cmd = ["steps/train_dnn.sh", "--num-procs", "2", "D", str(conf), "dump", "exp/dv", "exp/dnn_PH"]
    proc = run(cmd, recipe)
    log = (recipe / "exp/dnn_PH/log/train.log").read_text()
    assert "data-parallel over 2 processes (torchrun, gloo): global batch 50, 25 frames per process" in log, log
    assert log.count("dnn_train: system D") == 1 and "epoch 2:" in log  # process 0 alone logs
    assert (recipe / "exp/dnn_PH/best.pt").is_file() and (recipe / "exp/dnn_PH/.done").is_file()
    assert "best dev loss" in proc.stdout
    again = run(cmd, recipe)
    assert "is trained; nothing to do" in again.stdout
    bad = run([*cmd[:2], "0", *cmd[3:]], recipe, check=False)
    assert bad.returncode != 0 and "--num-procs 0: must be a positive integer" in bad.stderr

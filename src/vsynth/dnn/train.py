"""Stage 8: training (mini-batch SGD with momentum, dropout, early stopping on dev), checkpoints
per epoch plus the best, resuming, a training curve and a log."""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from vsynth.dnn.config import DnnConfig, load_dnn_config, load_network_config  # noqa: F401 (re-exported)
from vsynth.dnn.data import FrameSet
from vsynth.dnn.distributed import shard_dropout, wrap
from vsynth.dnn.model import DNN
from vsynth.dnn.sparse import LazySGD
from vsynth.utils.fileio import save_torch, write_json


def build_model(config: DnnConfig, data: FrameSet, dense_positions: np.ndarray) -> DNN:
    torch.manual_seed(config.seed)
    return DNN(
        data.dim, dense_positions, data.targets.shape[1], config.hidden_layers, config.hidden_units, config.dropout
    )


def optimisers(model: DNN, lr: float, momentum: float) -> tuple[torch.optim.SGD, LazySGD]:
    """One SGD with momentum: torch's for the dense parameters, the row-lazy equivalent for the
    sparse first layer (its weight never gets a dense gradient). Step both after each backward."""
    dense_params = [p for name, p in model.named_parameters() if name != "sparse.weight"]
    return torch.optim.SGD(dense_params, lr=lr, momentum=momentum), LazySGD(model.sparse, lr, momentum)


def evaluate(model: DNN, data: FrameSet, batch: int = 4096, world=None) -> float:
    """The mean squared error over a set; in data-parallel training each process scores its share
    of the frames and the sums are added."""
    model.eval()
    lo, hi = (0, len(data)) if world is None else world.bounds(len(data))
    total = 0.0
    with torch.no_grad():
        for i in range(lo, hi, batch):
            j = min(i + batch, hi)
            a = torch.from_numpy(data.active[i:j])
            d = torch.from_numpy(data.dense[i:j])
            y = torch.from_numpy(data.targets[i:j])
            total += float(((model(a, d) - y) ** 2).sum())
    if world is not None:
        total = world.sum(total)
    return total / (len(data) * data.targets.shape[1])


def run_epoch(model: DNN, opt, lazy: LazySGD, frames, targets, batch_size: int, loss_of, seed: int, epoch: int,
              rng: np.random.Generator, net=None, world=None, on_batch=None) -> float:
    """One epoch of mini-batch SGD with momentum over ``frames`` (active positions, dense values)
    and their ``targets``, shuffled by ``rng``, its dropout masks seeded by ``seed`` and ``epoch``:
    the loop every network of vsynth trains with (the AAM DNNs of stage 8, the DV predictor's
    classifier). ``loss_of(outputs, targets, n)`` is the loss of a batch of ``n`` frames;
    ``on_batch(outputs, targets)`` sees each batch's outputs. With ``world`` each process takes its
    share of every global batch (``net``: the DistributedDataParallel wrapper). Returns the sum over
    the batches of the loss times the batch size."""
    model.train()
    model.seed_dropout(seed * 1000003 + epoch)  # dropout masks: deterministic per epoch
    order = rng.permutation(len(targets))
    # Shuffled copies once per epoch, so that every batch is a contiguous slice.
    active, dense = torch.from_numpy(frames[0][order]), torch.from_numpy(frames[1][order])
    targets = torch.from_numpy(targets[order])
    net = model if net is None else net
    total = 0.0
    for i in range(0, len(order), batch_size):
        n = min(batch_size, len(order) - i)  # the (global) batch
        lo, hi = (0, n) if world is None else world.bounds(n)
        s = slice(i + lo, i + hi)
        if world is not None:
            shard_dropout(model, (lo, hi, n))
        outputs = net(active[s], dense[s])
        loss = loss_of(outputs, targets[s], n)
        opt.zero_grad()
        loss.backward()
        opt.step()
        lazy.step(world, n)
        total += float(loss.detach()) * n
        if on_batch is not None:
            on_batch(outputs, targets[s])
    lazy.flush()
    return total


def _resume(out: Path, resume: bool, provenance: dict, model: DNN, opt, lazy: LazySGD, main: bool, world, log):
    """The state to resume from (history, best, since_best, first epoch, epoch times), or a fresh
    start: a run resumes from its last checkpoint only when that was trained on the same inputs;
    otherwise the old checkpoints go, and the log says why."""
    checkpoints = sorted(out.glob("epoch-*.pt"), key=lambda p: int(p.stem.split("-")[1]))
    state = None
    if main and resume and checkpoints:
        state = _load_checkpoint(checkpoints[-1])
        changed = _provenance_change(state.get("provenance"), provenance)
        if changed:
            log(f"not resuming from {checkpoints[-1]}: it was trained on other inputs ({changed}); training afresh")
            state = None
    if main and checkpoints and state is None:
        for stale in [*checkpoints, out / "best.pt"]:
            stale.unlink(missing_ok=True)
    if world is not None:  # process 0 decides; the others resume from the same checkpoint, or none
        start_from = world.broadcast(str(checkpoints[-1]) if state is not None else None)
        if not main and start_from is not None:
            state = _load_checkpoint(Path(start_from))
    if state is None:
        return {"train": [], "dev": []}, float("inf"), 0, 1, []
    if not isinstance(state.get("optimizer"), dict) or "sparse" not in state["optimizer"]:
        raise ValueError(f"{checkpoints[-1]}: not a checkpoint of this trainer; remove {out} to train afresh")
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["optimizer"]["dense"])
    lazy.load_state_dict(state["optimizer"]["sparse"])
    history = {"train": state["history"]["train"], "dev": state["history"]["dev"]}
    start_epoch = state["epoch"] + 1
    log(f"resuming from {checkpoints[-1]} (epoch {state['epoch']})")
    return history, state["best"], state["since_best"], start_epoch, resumed_seconds(out, start_epoch)


def resumed_seconds(out: Path, start_epoch: int) -> list[float]:
    """The seconds of the epochs before ``start_epoch`` that timings.json kept (NaN where it lost them)."""
    try:
        seconds = json.loads((out / "timings.json").read_text())[: start_epoch - 1]
    except (OSError, ValueError):
        seconds = []
    return seconds + [float("nan")] * (start_epoch - 1 - len(seconds))


def _check_finite(out: Path, epoch: int, losses: dict, learning_rate: float) -> None:
    for name, value in losses.items():
        if not math.isfinite(value):
            raise TrainingError(
                f"{out}: epoch {epoch}: the {name} loss is {value} (non-finite inputs or targets, or a"
                f" learning rate of {learning_rate} too high for this network)"
            )


def train(
    config: DnnConfig,
    train_set: FrameSet,
    dev_set: FrameSet,
    dense_positions: np.ndarray,
    out_dir,
    resume: bool = False,
    log=print,
    provenance: dict | None = None,
    world=None,
) -> dict:
    """Train, writing <out>/epoch-N.pt, best.pt, history.json and curve.png; returns the history.

    With ``world`` (a :class:`vsynth.dnn.distributed.World`: this process among those torchrun
    started) the training is data-parallel: each process takes its share of every global batch of
    ``batch_size`` frames, and all learn the same network as one process would (rounding aside;
    see :mod:`vsynth.dnn.distributed`). Process 0 logs and writes the files.

    Each checkpoint records ``provenance`` (what the network is trained on: the settings, the input
    archives, the statistics, the DVs). A killed run resumes from its last checkpoint only when that
    record matches; otherwise the old checkpoints go and training starts afresh, saying why. A loss
    that turns non-finite, or a run in which the dev loss never improved, is an error."""
    provenance = dict(provenance or {})
    # How long to train and on how many threads do not change what the epochs so far learnt.
    provenance["config"] = {k: v for k, v in asdict(config).items() if k not in ("max_epochs", "patience", "threads")}
    torch.set_num_threads(config.threads)
    main = world is None or world.rank == 0
    if not main:
        log = _quiet
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = build_model(config, train_set, dense_positions)
    opt, lazy = optimisers(model, config.learning_rate, config.momentum)
    # The checkpoints hold the losses; the epochs' wall times (which differ from run to run) are kept
    # apart in timings.json, so that a resumed run's checkpoints are byte-identical to a whole run's.
    history, best, since_best, start_epoch, seconds = _resume(
        out, resume, provenance, model, opt, lazy, main, world, log
    )
    net = model if world is None else wrap(model)
    rng = np.random.default_rng(config.seed)
    for _ in range(1, start_epoch):
        rng.permutation(len(train_set))  # the same shuffles as an uninterrupted run

    def mse(outputs, targets, n):  # a share's loss is its part of the global batch's mean: DDP sums the gradients
        err = (outputs - targets) ** 2
        return err.mean() if world is None else err.sum() / (n * targets.shape[1])

    for epoch in range(start_epoch, config.max_epochs + 1):
        if since_best >= config.patience:
            break
        t0 = time.time()
        frames = (train_set.active, train_set.dense)
        total = run_epoch(model, opt, lazy, frames, train_set.targets, config.batch_size, mse, config.seed, epoch,
                          rng, net, world)
        if world is not None:
            total = world.sum(total)
        dev_loss = evaluate(model, dev_set, world=world)
        _check_finite(out, epoch, {"training": total / len(train_set), "dev": dev_loss}, config.learning_rate)
        history["train"].append(total / len(train_set))
        history["dev"].append(dev_loss)
        seconds.append(time.time() - t0)
        if main:
            write_json(seconds, out / "timings.json")
        improved = dev_loss < best - config.min_delta
        if improved:
            best, since_best = dev_loss, 0
        else:
            since_best += 1
        state = {
            "model": model.state_dict(),
            "optimizer": {"dense": opt.state_dict(), "sparse": lazy.state_dict()},
            "epoch": epoch,
            "history": history,
            "best": best,
            "since_best": since_best,
            "config": asdict(config),
            "provenance": provenance,
        }
        # best.pt first: the epoch's checkpoint is what a resumed run starts after, so a run killed
        # between the two redoes this epoch (deterministically) and writes best.pt again
        if main and improved:
            _save(state, out / "best.pt")
        if main:
            _save(state, out / f"epoch-{epoch}.pt")
        log(
            f"epoch {epoch}: train {history['train'][-1]:.4f} dev {dev_loss:.4f} "
            f"({seconds[-1]:.1f} s, {len(train_set) / seconds[-1]:.0f} frames/s)"
            + (" *" if improved else "")
        )
    if world is not None:
        world.barrier()  # process 0's files are written
    if not (out / "best.pt").is_file() or not math.isfinite(best):
        epochs = len(history["dev"])
        raise TrainingError(f"{out}: the dev loss never improved in {epochs} epoch(s); no model was kept")
    history = {**history, "seconds": seconds}
    if main:
        write_json(history, out / "history.json")
        plot_curve(history, out / "curve.png")
    return history


def _quiet(*_args, **_kwargs) -> None:
    """The log of the processes other than 0 in data-parallel training."""


class TrainingError(ValueError):
    """Training that cannot give a usable model; names the exp dir."""


def _load_checkpoint(path: Path) -> dict:
    try:
        state = torch.load(path, weights_only=False)
    except Exception as e:  # noqa: BLE001 - a truncated or foreign file: torch raises several kinds
        raise ValueError(f"{path}: not a readable checkpoint ({type(e).__name__}: {str(e).splitlines()[0]})") from None
    if not isinstance(state, dict):
        raise ValueError(f"{path}: not a checkpoint of this trainer")
    return state


def _provenance_change(recorded, now: dict) -> str:
    """What differs between a checkpoint's record and the current inputs ("" when nothing)."""
    if not isinstance(recorded, dict):
        return "the checkpoint records no inputs"
    changed = sorted(k for k in set(recorded) | set(now) if recorded.get(k) != now.get(k))
    return ("changed: " + ", ".join(changed)) if changed else ""


def _save(state: dict, path: Path) -> None:
    save_torch(state, path)


def plot_curve(history: dict, png) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    epochs = np.arange(1, len(history["train"]) + 1)
    ax.plot(epochs, history["train"], label="train")
    ax.plot(epochs, history["dev"], label="dev")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (z-normalised outputs)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)

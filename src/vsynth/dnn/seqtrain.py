"""Stage 8 for the sequence models (:mod:`vsynth.dnn.seq`): Adam over batches of whole utterances,
the frame MSE or the MGE loss (:mod:`vsynth.dnn.mge`), early stopping on the dev loss, a checkpoint
per epoch and the best, resuming that gives the same files as a run that was never stopped."""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from vsynth.dnn.data import FrameSet
from vsynth.dnn.mge import frame_loss, generation_terms
from vsynth.dnn.seq import SeqModel, build_seq_model
from vsynth.dnn.seqconfig import SeqConfig, check_arch
from vsynth.dnn.train import (
    TrainingError,
    _check_finite,
    _load_checkpoint,
    _provenance_change,
    plot_curve,
    resumed_seconds,
)
from vsynth.utils.fileio import save_torch, write_json


def _spans(data: FrameSet, index) -> list[slice]:
    """The frames of the utterances ``index`` of a frame set."""
    return [slice(int(data.offsets[k]), int(data.offsets[k + 1])) for k in index]


def pad_batch(data: FrameSet, index, with_targets: bool = True):
    """Padded tensors of the utterances ``index`` of a frame set: active (B, T, A) int64, dense
    (B, T, nd), mask (B, T), targets (B, T, out) or None, and their lengths."""
    spans = _spans(data, index)
    lengths = [s.stop - s.start for s in spans]
    b, t = len(spans), max(lengths)
    active = np.zeros((b, t, data.active.shape[1]), np.int64)
    dense = np.zeros((b, t, data.dense.shape[1]), np.float32)
    mask = np.zeros((b, t), np.float32)
    targets = np.zeros((b, t, data.targets.shape[1]), np.float32) if with_targets else None
    for i, s in enumerate(spans):
        n = lengths[i]
        active[i, :n], dense[i, :n], mask[i, :n] = data.active[s], data.dense[s], 1.0
        if targets is not None:
            targets[i, :n] = data.targets[s]
    tensors = [torch.from_numpy(x) for x in (active, dense, mask)]
    return (*tensors, None if targets is None else torch.from_numpy(targets), lengths)


def pad_dvs(data: FrameSet, index) -> torch.Tensor:
    """The DV ids (B, T) of the utterances ``index``, -1 past each one's end (ignored by the loss)."""
    spans = _spans(data, index)
    out = np.full((len(spans), max(s.stop - s.start for s in spans)), -1, np.int64)
    for i, s in enumerate(spans):
        out[i, : s.stop - s.start] = data.dv_ids[s]
    return torch.from_numpy(out)


def dv_loss(logits: torch.Tensor, dvs: torch.Tensor) -> torch.Tensor:
    """The multi-task model's DV cross-entropy over the real frames."""
    return torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), dvs.reshape(-1), ignore_index=-1)


class Loss:
    """A config's training loss over a padded batch: the frame MSE (``mse``) or the MLPG
    trajectory's error (``mge``) plus ``mse_weight`` times the frame MSE; either plus
    ``variance_weight`` times the trajectories' log variance ratio (:func:`generation_terms`)."""

    def __init__(self, config: SeqConfig, stats: dict):
        self.config = config
        self.mean = np.asarray(stats["outputs_mean"], np.float64)
        self.std = np.asarray(stats["outputs_std"], np.float64)

    def _variance_weight(self, loss: str) -> float:
        return self.config.variance_weight if loss == self.config.loss else 0.0  # not in MGE's frame-MSE epochs

    def combine(self, frame, generation, spread, loss: str | None = None):
        """The loss ``loss`` (default the config's) from its terms: the frame MSE, the trajectory's
        error and the log variance ratio (:func:`generation_terms`)."""
        c = self.config
        loss = loss or c.loss
        variance_weight = self._variance_weight(loss)
        value = frame if loss == "mse" else generation
        if loss == "mge" and c.mse_weight:
            value = value + c.mse_weight * frame
        return value + variance_weight * spread if variance_weight else value

    def __call__(self, pred, targets, mask, lengths, loss: str | None = None) -> torch.Tensor:
        loss = loss or self.config.loss
        frame = frame_loss(pred, targets, mask)
        if loss == "mse" and not self._variance_weight(loss):
            return frame
        generation, spread = generation_terms(pred, targets, lengths, self.mean, self.std)
        return self.combine(frame, generation, spread, loss)


def evaluate(model: SeqModel, data: FrameSet, loss: Loss, batch: int = 16, kind: str | None = None) -> dict[str, float]:
    """The dev set's training loss, frame MSE and trajectory error (MGE, no extra terms), each a
    mean over its frames."""
    model.eval()
    totals = {"loss": 0.0, "frame_mse": 0.0, "generation": 0.0}
    multi = model.dv_classes > 0
    if multi:
        totals.update(dv_loss=0.0, dv_accuracy=0.0)
    frames = 0
    with torch.no_grad():
        for i in range(0, len(data.utts), batch):
            index = list(range(i, min(i + batch, len(data.utts))))
            active, dense, mask, targets, lengths = pad_batch(data, index)
            n = sum(lengths)
            if multi:
                pred, logits = model(active, dense, mask, with_dvs=True)
                dvs = pad_dvs(data, index)
                totals["dv_loss"] += float(dv_loss(logits, dvs)) * n
                totals["dv_accuracy"] += float(((logits.argmax(-1) == dvs) & (dvs >= 0)).sum())
            else:
                pred = model(active, dense, mask)
            frame = frame_loss(pred, targets, mask)
            generation, spread = generation_terms(pred, targets, lengths, loss.mean, loss.std)
            totals["loss"] += float(loss.combine(frame, generation, spread, kind)) * n
            totals["frame_mse"] += float(frame) * n
            totals["generation"] += float(generation) * n
            frames += n
    out = {k: v / frames for k, v in totals.items()}
    if multi:  # the training loss holds the DV term too
        out["loss"] += loss.config.dv_weight * out["dv_loss"]
    return out


def train_seq(
    config: SeqConfig,
    train_set: FrameSet,
    dev_set: FrameSet,
    dense_positions: np.ndarray,
    stats: dict,
    rate: float,
    out_dir,
    resume: bool = False,
    log=print,
    provenance: dict | None = None,
) -> dict:
    """Train a sequence model, writing <out>/epoch-N.pt, best.pt, history.json and curve.png;
    returns the history. A killed run resumes from its last checkpoint when that was trained on the
    same inputs and settings (the generators' states are in it: the files come out as a whole run's)."""
    provenance = dict(provenance or {})
    provenance["config"] = {k: v for k, v in asdict(config).items() if k not in ("max_epochs", "patience", "threads")}
    torch.set_num_threads(config.threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dv_classes = 0
    if config.dv_weight:
        if train_set.dv_ids is None or dev_set.dv_ids is None:
            raise ValueError(f"{out}: a multi-task model (dv_weight {config.dv_weight}) needs the frames' DV ids")
        dv_classes = int(max(train_set.dv_ids.max(), dev_set.dv_ids.max())) + 1
    model = build_seq_model(config, train_set.dim, dense_positions, train_set.targets.shape[1], rate, dv_classes)
    opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    loss_of = Loss(config, stats)
    rng = np.random.default_rng(config.seed)
    history = {"train": [], "dev": [], "dev_frame_mse": [], "dev_generation": []}
    if config.dv_weight:
        history.update(dev_dv_loss=[], dev_dv_accuracy=[])
    best, since_best, start, seconds = float("inf"), 0, 1, []
    checkpoints = sorted(out.glob("epoch-*.pt"), key=lambda p: int(p.stem.split("-")[1]))
    state = _load_checkpoint(checkpoints[-1]) if resume and checkpoints else None
    if state is not None:
        changed = _provenance_change(state.get("provenance"), provenance)
        if changed or "torch_rng" not in state:
            log(f"not resuming from {checkpoints[-1]}: {changed or 'not a sequence model checkpoint'}; training afresh")
            state = None
    if state is None:
        for stale in [*checkpoints, out / "best.pt"]:
            stale.unlink(missing_ok=True)
    else:
        check_arch(state.get("arch"), config, str(checkpoints[-1]))
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        history = {k: list(v) for k, v in state["history"].items()}
        best, since_best, start = state["best"], state["since_best"], state["epoch"] + 1
        seconds = resumed_seconds(out, start)
        log(f"resuming from {checkpoints[-1]} (epoch {state['epoch']})")
    n_utts = len(train_set.utts)
    for epoch in range(start, config.max_epochs + 1):
        # MGE refining the network the frame MSE trained first (its best epoch of mse_epochs, patience
        # aside), with a fresh optimiser at mge_learning_rate; the dev loss changes meaning, so the best
        # so far starts afresh
        kind = "mse" if epoch <= config.mse_epochs else config.loss
        if config.mse_epochs and epoch == config.mse_epochs + 1:
            model.load_state_dict(_load_checkpoint(out / "best.pt")["model"])
            opt = torch.optim.Adam(model.parameters(), lr=config.mge_learning_rate or config.learning_rate,
                                   weight_decay=config.weight_decay)
            best, since_best = float("inf"), 0
            log(f"epoch {epoch}: MGE from the frame-MSE network of dev loss {min(history['dev']):.4f}")
        if since_best >= config.patience and kind == config.loss:
            break
        t0 = time.time()
        model.train()
        order = rng.permutation(n_utts)
        total, frames = 0.0, 0
        for i in range(0, n_utts, config.batch_utts):
            index = order[i : i + config.batch_utts]
            active, dense, mask, targets, lengths = pad_batch(train_set, index)
            if dv_classes:
                pred, logits = model(active, dense, mask, with_dvs=True)
                loss = loss_of(pred, targets, mask, lengths, kind)
                loss = loss + config.dv_weight * dv_loss(logits, pad_dvs(train_set, index))
            else:
                loss = loss_of(model(active, dense, mask), targets, mask, lengths, kind)
            opt.zero_grad()
            loss.backward()
            if config.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            opt.step()
            total += float(loss.detach()) * sum(lengths)
            frames += sum(lengths)
        dev = evaluate(model, dev_set, loss_of, kind=kind)
        _check_finite(out, epoch, {"training": total / frames, "dev": dev["loss"]}, config.learning_rate)
        history["train"].append(total / frames)
        history["dev"].append(dev["loss"])
        history["dev_frame_mse"].append(dev["frame_mse"])
        history["dev_generation"].append(dev["generation"])
        if dv_classes:
            history["dev_dv_loss"].append(dev["dv_loss"])
            history["dev_dv_accuracy"].append(dev["dv_accuracy"])
        seconds.append(time.time() - t0)
        write_json(seconds, out / "timings.json")
        improved = dev["loss"] < best - config.min_delta
        if improved:
            best, since_best = dev["loss"], 0
        else:
            since_best += 1
        state = {
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "arch": config.arch(),
            "epoch": epoch,
            "history": history,
            "best": best,
            "since_best": since_best,
            "config": asdict(config),
            "provenance": provenance,
            "numpy_rng": rng.bit_generator.state,
            "dv_classes": dv_classes,
            "torch_rng": torch.get_rng_state(),
        }
        if improved:
            save_torch(state, out / "best.pt")
        save_torch(state, out / f"epoch-{epoch}.pt")
        log(
            f"epoch {epoch}: train {history['train'][-1]:.4f} dev {dev['loss']:.4f} (frame MSE "
            f"{dev['frame_mse']:.4f}, trajectory {dev['generation']:.4f}"
            + (f", DV accuracy {dev['dv_accuracy']:.3f}" if dv_classes else "")
            + f"; {seconds[-1]:.1f} s, "
            f"{frames / seconds[-1]:.0f} frames/s)" + (" *" if improved else "")
            + (f" [{kind}]" if config.mse_epochs else "")
        )
    if not (out / "best.pt").is_file() or not math.isfinite(best):
        raise TrainingError(f"{out}: the dev loss never improved in {len(history['dev'])} epoch(s); no model was kept")
    history = {**history, "seconds": seconds}
    write_json(history, out / "history.json")
    plot_curve(history, out / "curve.png")
    return history

"""A trained system's synthesis, the one path every caller takes: stage 9 (``vsynth.bin.dnn_synth``,
on a dump's archives) and :mod:`vsynth.api` (on frames made in memory). Forward pass,
de-normalisation with the training statistics, MLPG with the per-dimension variances of the
training outputs (optionally with global variance, Toda & Tokuda 2007). No torch: the networks run
in numpy (:mod:`vsynth.dnn.infer`, :mod:`vsynth.dnn.seqinfer`)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsynth.dnn.data import FrameSet, load_stats
from vsynth.dnn.systems import FeatureSystem, dense_positions, read_system
from vsynth.features.frames import dimension


class SynthesisError(ValueError):
    """A trained system that cannot synthesise what it was given; the message names the file."""


@dataclass
class TrainedSystem:
    exp: Path  # the model dir (best.pt, input.json, stats.npz)
    info: dict  # input.json: features, input_dim, model
    system: FeatureSystem
    stats: dict[str, np.ndarray]
    num_dvs: int
    rate: float  # the frame rate of its inputs and outputs
    model: object  # SparseNetwork or SeqNetwork: (active, dense) -> normalised outputs

    @property
    def window(self) -> int:
        return self.system.window(self.rate)

    def check(self, frames: FrameSet, where: str) -> None:
        if frames.dim != self.info["input_dim"]:
            raise SynthesisError(
                f"{self.exp} was trained on inputs of {self.info['input_dim']} dimensions, but {where} gives "
                f"{frames.dim} for system {self.info['features']}"
            )


def load_system(
    exp_dir: str | os.PathLike,
    features: str | os.PathLike,
    num_dvs: int,
    rate: float,
    stats_path: str | os.PathLike | None = None,
) -> TrainedSystem:
    """The trained system of ``exp_dir`` (stage 8's best.pt, input.json and its copy of the
    statistics, stats.npz), its feature system read from ``features`` (a feature-system file, or a
    dir of them, ``<dir>/<input.json's features>.yaml``), for inputs at ``rate`` fps with
    ``num_dvs`` DV classes."""
    from vsynth.dnn.infer import load_trained
    from vsynth.dnn.seqinfer import load_seq_trained

    exp = Path(exp_dir)
    info = json.loads((exp / "input.json").read_text())
    features = Path(features)
    system = read_system(features / f"{info['features']}.yaml" if features.is_dir() else features)
    stats_path = Path(stats_path) if stats_path else exp / "stats.npz"
    if not stats_path.is_file():
        raise SynthesisError(f"{stats_path}: no normalisation statistics (stage 8 writes them)")
    stats = load_stats(stats_path)
    window = system.window(rate)
    dim = dimension(system.groups, num_dvs, window)
    positions = dense_positions(system.groups, num_dvs, window)
    out_dim = len(stats["outputs_mean"])
    if dim != info["input_dim"]:
        raise SynthesisError(
            f"{exp} was trained on inputs of {info['input_dim']} dimensions, but system {info['features']} with "
            f"{num_dvs} DVs at {rate:g} fps gives {dim}"
        )
    if system.streaming and info.get("model", "dnn") != "dnn":
        raise SynthesisError(f"{exp}: a streaming feature system ({info['features']}) needs the frame-by-frame "
                             f"network (model dnn), not {info.get('model')}")
    try:
        if info.get("model", "dnn") == "dnn":
            model = load_trained(exp / "best.pt", dim, positions, out_dim)
        else:  # a sequence model (vsynth.dnn.seq): the whole utterance at once
            model = load_seq_trained(exp / "best.pt", rate, dim, len(positions), out_dim)
    except ValueError as e:
        raise SynthesisError(str(e)) from None
    return TrainedSystem(exp, info, system, stats, num_dvs, rate, model)


def check_gv(ts: TrainedSystem) -> None:
    """Raises unless the system's statistics hold what MLPG with GV needs."""
    if "gv_mean" not in ts.stats:
        raise SynthesisError(
            f"{ts.exp}/stats.npz holds no global-variance statistics (written by stage 7 since MLPG with GV "
            "exists); rerun stages 7 and 8, or synthesise without --gv"
        )


def trajectories(
    ts: TrainedSystem, frames: FrameSet, gv: bool = False, gv_weight: float = 1.0
) -> list[tuple[str, np.ndarray]]:
    """``(utt, static AAM trajectory, float32)`` of every utterance of ``frames``: the network's
    outputs de-normalised, smoothed by MLPG (with GV where asked). A streaming system's are smoothed
    by the sliding-window MLPG its stream uses (:class:`vsynth.mlpg.StreamingMLPG`; GV, which needs
    the whole utterance, does not apply to it), so that these are the frames its stream gives."""
    from vsynth.mlpg import StreamingMLPG, mlpg, mlpg_gv

    stats = ts.stats
    streaming = ts.system.streaming
    gv = gv and not streaming
    if gv:
        check_gv(ts)
    mean, std = stats["outputs_mean"], stats["outputs_std"]
    items = []
    for k, utt in enumerate(frames.utts):
        s, e = frames.offsets[k], frames.offsets[k + 1]
        pred = ts.model(frames.active[s:e], frames.dense[s:e])
        if streaming:
            traj = StreamingMLPG(std**2, **ts.system.mlpg(ts.rate)).run(pred * std + mean)
        elif gv:
            traj = mlpg_gv(pred * std + mean, std**2, stats["gv_mean"], stats["gv_var"], gv_weight)
        else:
            traj = mlpg(pred * std + mean, std**2)
        items.append((utt, traj.astype(np.float32)))
    return items

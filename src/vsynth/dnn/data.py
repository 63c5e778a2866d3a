"""Training data from the stage-7 archives: per-frame one-hot positions (for the sparse first layer),
the dense part (acoustic classes and z-normalised numerics) and z-normalised outputs."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vsynth.data.datadir import read_frame_rate
from vsynth.features.frames import (
    ID_COLUMNS,
    NUM_INDEX,
    NUMERIC_GROUPS,
    NUMERIC_NAMES,
    Compact,
    active_indices,
    bound_lookahead,
    dimension,
)
from vsynth.features.generalise import InputRange
from vsynth.features.outputs import floor_std
from vsynth.utils.kaldi_io import load_scp

if TYPE_CHECKING:
    from vsynth.dnn.systems import FeatureSystem


@dataclass
class FrameSet:
    utts: list[str]
    offsets: np.ndarray  # (U + 1,) frame offsets of the utterances
    active: np.ndarray  # (N, n_active) int64 positions of ones
    dense: np.ndarray  # (N, n_dense) float32
    targets: np.ndarray  # (N, n_out) float32, z-normalised; (N, 0) for a dump of inputs only
    dim: int  # dense input dimension of the system
    window: int  # frames each side of the unit windows, at the dump's frame rate
    clipped: dict[str, int] = field(default_factory=dict)  # utterance -> frames with a numeric clipped
    outside: dict[str, str] = field(default_factory=dict)  # utterance -> which numerics, how far
    dv_ids: np.ndarray | None = None  # (N,) the frames' DV ids (0: none), the targets of a multi-task model


    def __len__(self) -> int:
        return len(self.active)


def load_stats(path: str | os.PathLike) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def load_frames(
    dump_dir: str | os.PathLike,
    system: FeatureSystem,
    num_dvs: int,
    stats: dict[str, np.ndarray],
    utts: list[str] | None = None,
    outputs: bool = True,
    dv_ids: bool = False,
) -> FrameSet:
    """The frames of a dump dir as a feature system sees them, its windows in frames at the dump's
    ``frame_rate``; with ``outputs=False`` the inputs alone (a dump made from labels with no AAM
    stream has no outputs.scp, and synthesis needs none); with ``dv_ids=True`` each frame's DV id
    as well (the dump's DV tier, whatever the system reads: the targets of a multi-task model)."""

    d = Path(dump_dir)
    ids = load_scp(d / "ids.scp", dim=len(ID_COLUMNS))
    try:
        nums = load_scp(d / "numerics.scp", dim=len(NUMERIC_NAMES))
    except ValueError as e:  # another vsynth's layout (the numerics grew with the streaming system's columns)
        raise type(e)(f"{e}: written by another version of vsynth (the numerics grew); rerun the stage that "
                      "wrote it (stage 7 for dump/)") from None
    if outputs and not (d / "outputs.scp").is_file():
        raise FileNotFoundError(f"{d}/outputs.scp: this dump holds inputs only (stage 7 without AAM features)")
    outs = load_scp(d / "outputs.scp", dim=len(stats["outputs_mean"])) if outputs else None
    utts = sorted(ids.keys()) if utts is None else utts
    items = ((u, ids[u], nums[u], None if outs is None else outs[u]) for u in utts)
    rate = read_frame_rate(d)
    return frame_set(items, system, num_dvs, stats, system.window(rate), str(d), dv_ids, system.input_ahead(rate))


def frame_set(
    items,
    system: FeatureSystem,
    num_dvs: int,
    stats: dict[str, np.ndarray],
    window: int,
    where: str = "inputs",
    dv_ids: bool = False,
    ahead: int | None = None,
) -> FrameSet:
    """The :class:`FrameSet` of utterances in hand: ``items`` yields ``(utt, ids, numerics,
    outputs or None)``, the compact archives' matrices (stage 7's float32 ids and numerics; the
    outputs with deltas). :func:`load_frames` reads them from a dump; synthesis in memory
    (:mod:`vsynth.api`) gives those stage 7 would have written, so both take the same frames.
    ``ahead``: a streaming system's input look-ahead in frames (``system.input_ahead(rate)``): the
    inputs as bounded by :func:`vsynth.features.frames.bound_lookahead`."""
    groups = system.groups
    num_mean, num_std = stats["numerics_mean"], floor_std(stats["numerics_std"])
    if len(num_mean) != len(NUMERIC_NAMES):
        raise ValueError(f"{where}: statistics of {len(num_mean)} numerics, the features have {len(NUMERIC_NAMES)}")
    # Numerics outside the training range (a longer sentence, a count never seen) are clipped to it,
    # and counted per utterance (vsynth.features.generalise).
    if "numerics_min" not in stats or "numerics_max" not in stats:
        raise ValueError(f"{where}: statistics written by an older vsynth (no numerics range); rerun stage 7")
    low, high = np.array(stats["numerics_min"], np.float64), np.array(stats["numerics_max"], np.float64)
    # Only the columns the system's groups read are clipped and counted: the others (the look-ahead
    # columns, the DV tier's of a system without DV inputs) are read by nothing, so never out of range.
    read = {NUM_INDEX[n] for g in groups if g in NUMERIC_GROUPS for n in NUMERIC_GROUPS[g]}
    unread = [k for k in range(len(NUMERIC_NAMES)) if k not in read]
    low[unread], high[unread] = -np.inf, np.inf
    numeric_range = InputRange(low, high)
    out_mean, out_std = stats["outputs_mean"], stats["outputs_std"]
    utts, actives, denses, targets, offsets, clipped, outside, dvs = [], [], [], [], [0], {}, {}, []
    have_outputs = None
    for utt, ids, nums, y in items:
        utts.append(utt)
        raw = np.asarray(nums, np.float64)
        ids, known = np.asarray(ids), None
        if ahead is not None:
            ids, raw, known = bound_lookahead(ids, raw, ahead, window)
        inside, rows = numeric_range.clip(raw)
        if rows.any():
            clipped[utt] = int(rows.sum())
            outside[utt] = numeric_range.outside(raw, NUMERIC_NAMES)
        raw = inside
        c = Compact(np.asarray(ids).astype(np.int32), (raw - num_mean) / num_std, known)
        dvs.append(c.ids[:, ID_COLUMNS.index("dv")].astype(np.int64))
        act, dense, _ = active_indices(c, groups, num_dvs, window)
        actives.append(act)
        denses.append(dense)
        have_outputs = y is not None
        if y is None:
            offsets.append(offsets[-1] + len(act))
            continue
        y = np.asarray(y)
        if len(y) != len(act):
            raise ValueError(f"{where}: utterance {utt}: {len(act)} input frames but {len(y)} output frames")
        if y.shape[1] != len(out_mean):
            raise ValueError(
                f"{where}: utterance {utt}: outputs of {y.shape[1]} dimensions, statistics of {len(out_mean)}"
            )
        targets.append(((y - out_mean) / out_std).astype(np.float32))
        offsets.append(offsets[-1] + len(y))
    if not utts:
        raise ValueError(f"{where}: no utterances")
    return FrameSet(
        utts,
        np.array(offsets),
        np.vstack(actives),
        np.vstack(denses).astype(np.float32),
        np.vstack(targets) if have_outputs else np.zeros((offsets[-1], 0), np.float32),
        dimension(groups, num_dvs, window),
        window,
        clipped,
        outside,
        np.concatenate(dvs) if dv_ids else None,
    )

"""Stage 7: dump the compact inputs and the outputs of every utterance to Kaldi archives.

The inputs come from stage 6's labels alone (both tiers, read back into a
:class:`~vsynth.labels.context.Structure`); the outputs from the AAM features of the data dir.
Streams of one utterance must agree in length: the labels' end and the AAM feature
frames may differ by at most ``tolerance`` frames, and are then cut or padded to the AAM frames (the
difference is logged); a larger mismatch is an error that names the utterance.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from vsynth.data.datadir import feat_dim, read_frame_rate
from vsynth.features.frames import compact_features
from vsynth.features.outputs import RunningStats, with_deltas
from vsynth.labels.context import LabelError, load_labels, read_label_scps
from vsynth.utils.fileio import atomic_path, write_text
from vsynth.utils.kaldi_io import ArchiveError, check_matrix, iter_scp, load_scp, write_ark


class StreamLengthError(ValueError):
    pass


def check_lengths(utt: str, label_frames: int, feat_frames: int, tolerance: int) -> int:
    """Returns the difference; raises beyond the tolerance."""
    diff = label_frames - feat_frames
    if abs(diff) > tolerance:
        raise StreamLengthError(
            f"utterance {utt}: labels cover {label_frames} frames but the AAM stream has "
            f"{feat_frames} (tolerance {tolerance})"
        )
    return diff


def dump_set(
    label_dir: str | os.PathLike,
    data_dir: str | os.PathLike | None,
    dv_names: list[str],
    out_dir,
    tolerance: int = 5,
    log=sys.stderr,
    *,
    rate: float,
) -> dict:
    """Archives of every utterance that stage 6 labelled in ``label_dir``. With a ``data_dir`` (its
    feats.scp and frame_rate), the outputs too, and the frames are the AAM stream's; without one
    (a data dir with no video, or the synthesis of a test set), inputs only, and the frames are the
    labels' (the end of the last phone). ``rate`` is the inputs' frame rate, which a data dir's
    frame_rate must equal."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = read_label_scps(label_dir)
    feats = None
    if data_dir is not None:
        data = Path(data_dir)
        if read_frame_rate(data) != rate:
            raise ValueError(f"{data}/frame_rate: {read_frame_rate(data):g} fps, not the inputs' {rate:g}")
        dim = feat_dim(data)
        # Read whole (a truncated archive stops the stage, naming it); each utterance's matrix is then
        # checked on its own (dimension, finite values), and a bad one is skipped and named.
        feats = load_scp(data / "feats.scp", finite=False)
    dv_index = {n: i for i, n in enumerate(dv_names)}
    ids, nums, outs, bad, trims = [], [], [], [], []
    for utt in sorted(feats.keys()) if feats is not None else sorted(labels):
        try:
            if utt not in labels:
                raise LabelError(f"utterance {utt}: no labels in {label_dir}")
            st = load_labels(utt, *labels[utt])
            label_frames = int(round(st.phones[-1].end * rate))
            if label_frames < 1:
                raise LabelError(f"utterance {utt}: its labels cover no frame")
            num_frames = label_frames
            if feats is not None:
                y = check_matrix(feats[utt], f"{data}/feats.scp", utt, dim)
                diff = check_lengths(utt, label_frames, len(y), tolerance)
                if diff:
                    trims.append(f"{utt} {diff}\n")
                num_frames = len(y)
            if st.dvs and not dv_index:
                raise ValueError(
                    f"{label_dir}: utterance {utt}: its labels hold DVs ({st.dvs[0].symbol}) but no DV model was given "
                    "(stage 4's dv_model.npz, which names the DV inventory): rerun from stage 4"
                )
            if st.dvs:
                dv_frames = int(round(st.dvs[-1].end * rate))
                check_lengths(utt, dv_frames, num_frames, tolerance)
            c = compact_features(st, num_frames, dv_index, rate)
        except (LabelError, StreamLengthError, ArchiveError, KeyError) as e:
            print(f"dump_features: WARNING: skipping {utt}: {e}", file=log)
            bad.append(f"{utt} {e}\n")
            continue
        ids.append((utt, c.ids.astype(np.float32)))
        nums.append((utt, c.numerics))
        if feats is not None:
            outs.append((utt, with_deltas(y)))
    write_ark(out / "ids", ids)
    write_ark(out / "numerics", nums)
    if feats is not None:
        write_ark(out / "outputs", outs)
    else:
        for stale in ("outputs.scp", "outputs.ark"):
            (out / stale).unlink(missing_ok=True)
    for name, lines in (("bad", bad), ("length_adjusted", trims)):
        write_text(out / name, "".join(lines))
    write_text(out / "utt2num_frames", "".join(f"{u} {len(m)}\n" for u, m in ids))
    write_text(out / "frame_rate", f"{rate:g}\n")
    return {"utterances": len(ids), "skipped": len(bad), "length_adjusted": len(trims)}


def compute_stats(dump_dir: str | os.PathLike, out_path: str | os.PathLike) -> dict:
    """Mean, standard deviation and range of the numerics and outputs of a (training) dump, and the
    global-variance statistics of its static outputs."""
    from vsynth.mlpg import gv_statistics

    d = Path(dump_dir)
    stats = {}
    statics = []
    for name in ("numerics", "outputs"):
        acc = RunningStats()
        for _, m in iter_scp(d / f"{name}.scp"):
            acc.add(m)
            if name == "outputs":
                statics.append(np.asarray(m)[:, : m.shape[1] // 3])
        stats[f"{name}_mean"], stats[f"{name}_std"] = acc.mean_std()
        stats[f"{name}_frames"] = np.array(acc.n)
        stats[f"{name}_min"], stats[f"{name}_max"] = acc.min, acc.max
    # Global variance of the static AAM trajectories, for MLPG with GV (stage 9's --gv).
    stats["gv_mean"], stats["gv_var"] = gv_statistics(statics)
    with atomic_path(out_path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **stats)
    return stats

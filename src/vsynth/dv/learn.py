"""Stage 4: learn dynamic visemes on the training set and label utterances with them.

Outputs of :func:`learn_dvs` in the exp dir: ``dv_model.npz`` (centroids and normalisation),
``inventory.json`` (per DV: count, mean length, phone co-occurrence with full and partial phones),
``report.md`` (gestures per second, mean length, cluster sizes, phones per DV) and ``montage.png``
(each DV's mean lip-shape trajectory drawn from the AAM shape model).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.data.ctm import Segment, overlapping
from vsynth.dv.cluster import DvModel, learn
from vsynth.dv.segment import boundaries
from vsynth.media import tile_grid, write_png
from vsynth.utils.fileio import atomic_path, atomic_write


@dataclass
class DvConfig:
    """conf/dv.yaml states and documents every value."""

    RANGES = {
        "num_classes": "[2, inf)", "speed_params": "[1, inf)", "parameter": "[0, inf)",
        "smooth_ms": "[0, inf)", "min_length_ms": "(0, inf)", "length": "[2, inf)", "num_params": "[1, inf)",
        "gesture_duration_weight": "[0, inf)", "seed": "[0, inf)", "restarts": "[1, inf)",
    }

    num_classes: int
    signal: str  # speed (of the leading parameters) | parameter (one parameter's acceleration)
    speed_params: int  # leading AAM parameters whose speed is the segmentation signal
    parameter: int  # the parameter, for signal: parameter
    smooth_ms: float  # Gaussian smoothing of the signal (its sigma), ms
    min_length_ms: float  # shortest gesture, ms (at least one frame at any rate)
    length: int  # frames a gesture is resampled to
    num_params: int  # AAM parameters describing a gesture
    gesture_duration_weight: float  # of the z-normalised log duration (trajectory dimensions: unit mean variance)
    seed: int
    restarts: int


def load_dv_config(path: str | os.PathLike | None) -> DvConfig:
    from vsynth.utils.config import load_dataclass

    config = load_dataclass(DvConfig, path)
    if config.num_classes < 2 or not config.min_length_ms > 0 or config.length < 2 or config.smooth_ms < 0:
        raise ValueError("num_classes must be >= 2, min_length_ms > 0, smooth_ms >= 0 and length >= 2")
    return config


def in_frames(config: DvConfig, frame_rate: float) -> tuple[float, int]:
    """The smoothing (sigma, frames) and the shortest gesture (frames, at least 1) at a frame rate:
    20 ms and 40 ms are 2.0 and 4 frames at 100 fps, 1.0 and 2 at 50."""
    smooth = config.smooth_ms * frame_rate / 1000.0
    return smooth, max(1, int(round(config.min_length_ms * frame_rate / 1000.0)))


def dv_symbol(index: int) -> str:
    return f"dv{index + 1:03d}"


def segment_all(feats: dict[str, np.ndarray], config: DvConfig, frame_rate: float) -> dict[str, np.ndarray]:
    smooth, min_length = in_frames(config, frame_rate)
    return {
        utt: boundaries(m, config.signal, config.speed_params, smooth, config.parameter, min_length)
        for utt, m in feats.items()
    }


def gestures_of(feats: dict[str, np.ndarray], cuts: dict[str, np.ndarray], num_params: int):
    out, where = [], []
    for utt in sorted(feats):
        m, b = feats[utt], cuts[utt]
        for s, e in zip(b[:-1], b[1:]):
            out.append(m[s:e, :num_params])
            where.append((utt, int(s), int(e)))
    return out, where


def to_ctm(where, labels, frame_rate: float) -> dict[str, list[Segment]]:
    ctm: dict[str, list[Segment]] = {}
    for (utt, s, e), lab in zip(where, labels):
        ctm.setdefault(utt, []).append(Segment(s / frame_rate, e / frame_rate, dv_symbol(int(lab))))
    return ctm


def phone_cooccurrence(where, labels, phones: dict[str, list[Segment]], frame_rate: float, num_classes: int):
    """Per DV: Counters of phones lying fully inside its instances, and of phones only overlapping them."""
    full = [Counter() for _ in range(num_classes)]
    partial = [Counter() for _ in range(num_classes)]
    per_instance = []
    for (utt, s, e), lab in zip(where, labels):
        ds, de = s / frame_rate, e / frame_rate
        segs = phones.get(utt, [])
        inside = overlapping(segs, ds, de)
        for p in (segs[i] for i in inside):
            if p.start >= ds - 1e-9 and p.end <= de + 1e-9:
                full[lab][p.symbol] += 1
            else:
                partial[lab][p.symbol] += 1
        per_instance.append(len(inside))
    return full, partial, np.array(per_instance)


def save_dv_model(model: DvModel, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(
                f,
                centroids=model.centroids,
                mean=model.mean,
                std=model.std,
                length=model.length,
                num_params=model.num_params,
                duration_weight=model.duration_weight,
            )


def load_dv_model(path: str | os.PathLike) -> DvModel:
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no DV model (run stage 4)")
    z = np.load(path)
    return DvModel(
        z["centroids"], z["mean"], z["std"], int(z["length"]), int(z["num_params"]), float(z["duration_weight"])
    )


def learn_dvs(
    feats: dict[str, np.ndarray],
    phones: dict[str, list[Segment]],
    config: DvConfig,
    frame_rate: float,
    out_dir: str | os.PathLike,
    aam=None,
    jobs: int = 1,
) -> tuple[DvModel, dict[str, list[Segment]], dict]:
    """``jobs``: k-means restarts run in parallel (the result does not depend on it)."""

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dims = {m.shape[1] for m in feats.values()}
    if len(dims) != 1:
        raise ValueError(f"feature streams of different dimensions: {sorted(dims)}")
    num_params = min(config.num_params, dims.pop())
    cuts = segment_all(feats, config, frame_rate)
    gestures, where = gestures_of(feats, cuts, num_params)
    model, labels = learn(
        gestures,
        config.num_classes,
        config.seed,
        config.length,
        num_params,
        config.gesture_duration_weight,
        config.restarts,
        jobs,
    )
    save_dv_model(model, out / "dv_model.npz")
    full, partial, per_instance = phone_cooccurrence(where, labels, phones, frame_rate, config.num_classes)
    counts = np.bincount(labels, minlength=config.num_classes)
    lengths = np.array([e - s for _, s, e in where])
    inventory = []
    for k in range(config.num_classes):
        members = lengths[labels == k]
        inventory.append(
            {
                "dv": dv_symbol(k),
                "count": int(counts[k]),
                "mean_frames": float(members.mean()) if len(members) else 0.0,
                "full_phones": dict(full[k].most_common()),
                "partial_phones": dict(partial[k].most_common()),
            }
        )
    total_seconds = sum(len(m) for m in feats.values()) / frame_rate
    stats = {
        "utterances": len(feats),
        "gestures": len(gestures),
        "seconds": total_seconds,
        "gestures_per_second": len(gestures) / total_seconds,
        "mean_frames": float(lengths.mean()),
        "median_frames": float(np.median(lengths)),
        "frame_rate": frame_rate,
        "num_classes": config.num_classes,
        "cluster_size": {
            "min": int(counts.min()),
            "median": float(np.median(counts)),
            "max": int(counts.max()),
            "empty": int((counts == 0).sum()),
        },
        "phones_per_dv": float(per_instance.mean()),
        "full_phones_per_dv": sum(sum(c.values()) for c in full) / len(gestures),
    }
    if aam is not None:
        all_lips = [centroid_lips(model, aam, k) for k in range(len(model.centroids))]
        motion = lip_motion(all_lips)
        stats["lip_motion_px"] = {
            "median": float(np.median(motion)),
            "under_0.5": int((motion < 0.5).sum()),
            "under_1": int((motion < 1.0).sum()),
        }
        for d, m in zip(inventory, motion):
            d["lip_motion_px"] = float(m)
    with atomic_write(out / "inventory.json") as f:
        json.dump({"config": asdict(config), "stats": stats, "dvs": inventory}, f, indent=1)
        f.write("\n")
    write_report(stats, counts, inventory, out / "report.md")
    if aam is not None:
        write_dv_montage(all_lips, out / "montage.png")
    return model, to_ctm(where, labels, frame_rate), stats


def label_utterances(
    feats: dict[str, np.ndarray], model: DvModel, config: DvConfig, frame_rate: float
) -> dict[str, list[Segment]]:
    cuts = segment_all(feats, config, frame_rate)
    gestures, where = gestures_of(feats, cuts, model.num_params)
    return to_ctm(where, model.assign(gestures), frame_rate)


def write_report(stats: dict, counts: np.ndarray, inventory: list, path) -> None:
    hist, edges = np.histogram(counts, bins=[0, 1, 10, 25, 50, 100, 200, 400, 10**9])
    lines = [
        "# Dynamic visemes",
        "",
        *header_lines(),
        "| statistic | value |",
        "|---|---|",
        f"| utterances | {stats['utterances']} |",
        f"| gestures | {stats['gestures']} |",
        f"| gestures per second | {stats['gestures_per_second']:.2f} |",
        f"| mean / median gesture length (frames at {stats['frame_rate']:g} fps) | {stats['mean_frames']:.1f} / "
        f"{stats['median_frames']:.0f} |",
        f"| classes | {stats['num_classes']} |",
        f"| cluster size min / median / max | {stats['cluster_size']['min']} / {stats['cluster_size']['median']:.0f} / "
        f"{stats['cluster_size']['max']} |",
        f"| phones overlapping a DV (mean) | {stats['phones_per_dv']:.2f} |",
        f"| phones fully inside a DV (mean) | {stats['full_phones_per_dv']:.2f} |",
    ]
    if "lip_motion_px" in stats:
        m = stats["lip_motion_px"]
        lines += [
            f"| lip motion of a DV's mean trajectory, median (AAM-frame px) | {m['median']:.2f} |",
            f"| DVs whose lips move less than 0.5 / 1 px | {m['under_0.5']} / {m['under_1']} |",
        ]
    lines += [
        "",
        "| cluster size | classes |",
        "|---|---|",
    ]
    for n, lo, hi in zip(hist, edges[:-1], edges[1:]):
        lines.append(f"| {lo}-{hi - 1 if hi < 10**9 else 'more'} | {n} |")
    lines += ["", "| DV | count | mean frames | most frequent phones (full; partial) |", "|---|---|---|---|"]
    for d in sorted(inventory, key=lambda d: -d["count"])[:20]:
        full = " ".join(list(d["full_phones"])[:4])
        part = " ".join(list(d["partial_phones"])[:4])
        lines.append(f"| {d['dv']} | {d['count']} | {d['mean_frames']:.1f} | {full}; {part} |")
    with atomic_write(path) as f:
        f.write("\n".join(lines) + "\n")


def centroid_lips(model: DvModel, aam, index: int) -> np.ndarray:
    """(length, 20, 2) outer and inner lip points of a DV's mean trajectory, in the AAM's frame."""
    traj = model.centroid_trajectory(index)
    c = np.zeros((len(traj), aam.dim))
    c[:, : traj.shape[1]] = traj
    return np.stack([aam.shape_from_params(aam.decode(ci)[0], np.zeros(4)) for ci in c])[:, :20]


def lip_motion(all_lips: list[np.ndarray]) -> np.ndarray:
    """Per DV (its :func:`centroid_lips`), how far its lips move: the mean over the 20 lip points of
    each point's largest distance from its mean position over the DV's trajectory (AAM-frame
    pixels). A DV that is a gesture moves its lips; one split off by appearance alone barely does."""
    return np.array([float(np.linalg.norm(lips - lips.mean(0), axis=2).max(0).mean()) for lips in all_lips])


def write_dv_montage(all_lips: list[np.ndarray], png, columns: int = 16) -> None:
    """One tile per DV (its :func:`centroid_lips`): its mean lip-shape trajectory, outer and inner lip
    at each of its frames, from blue (start) to red (end)."""
    import cv2

    tiles = []
    for k, lips in enumerate(all_lips):
        lo, hi = lips.reshape(-1, 2).min(0), lips.reshape(-1, 2).max(0)
        scale = min(70 / max(hi[0] - lo[0], 1e-6), 40 / max(hi[1] - lo[1], 1e-6))
        tile = np.full((60, 80, 3), 255, np.uint8)
        for i, s in enumerate(lips):
            colour = (int(255 * (1 - i / (len(lips) - 1))), 0, int(255 * i / (len(lips) - 1)))
            pts = ((s - lo) * scale + (5, 12)) * 16
            cv2.polylines(tile, [np.round(pts[:12]).astype(np.int32)], True, colour, 1, cv2.LINE_AA, 4)
            cv2.polylines(tile, [np.round(pts[12:20]).astype(np.int32)], True, colour, 1, cv2.LINE_AA, 4)
        cv2.putText(tile, dv_symbol(k), (2, 9), cv2.FONT_HERSHEY_SIMPLEX, 0.28, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(tile)
    write_png(png, tile_grid(tiles, columns, fill=255))

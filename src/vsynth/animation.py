"""Animation curves for animators: any system's AAM trajectory (or the tracked reference) as per-frame
landmarks, interpretable mouth curves and a viseme-weight track, at a chosen frame rate.

Per frame, at ``fps`` (frame m stands for the time (m + 0.5) / fps, the centre convention of the AAM
streams; resampled from the stream's rate by the cubic spline of :func:`vsynth.aam.track.downsample`):

- the 34 landmarks of :mod:`vsynth.landmarks` in pixels of the speaker background (stage 2's pose);
- ``lip_opening``: the inner-lip aperture at the middle (dlib 62-66), over the inter-ocular distance
  (IOD);
- ``mouth_width``: outer corner to corner (dlib 48-54), over the IOD;
- ``protrusion``: a proxy, (neutral width - width) / neutral width. A frontal view cannot see the lips
  push forward, but rounding them narrows the mouth: positive is narrower than at rest (rounded),
  negative wider (spread). The neutral face is the speaker background's;
- ``jaw_opening``: the chin (dlib 8) to the nostrils' centre (dlib 31-35) minus the same at rest,
  over the IOD;
- viseme weights in Rhubarb Lip Sync's mouth-shape set (A-H and X), the shape with the largest weight,
  and cues (runs of one shape, those shorter than ``min_cue`` merged into a neighbour), also as
  Rhubarb's own TSV (``<time>\\t<shape>``).

The weights are a Gaussian classifier of the frame's lips and jaw: each shape's prototype is the mean
tracked landmarks of the training set at the centres of its phones (:data:`RHUBARB`), the frames'
spread about their own prototype is pooled per coordinate (one diagonal covariance shared by the
shapes), and weight_s is proportional to exp(-z_s^2 / 2), z_s the standardised distance of the 29 lip
and jaw points from prototype s. The prior over shapes is uniform: with the training counts as priors
every frame of GRID's dev set came out B, the commonest shape. On GRID s1's dev set the most likely
shape at a phone's centre frame is that phone's Rhubarb shape for 34% of the 1568 phones (the
commonest shape, B, is 44% of them): speech coarticulates, and a tracked mouth at a phone's centre
is often not its canonical viseme.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_write

# Rhubarb Lip Sync's mouth shapes (its README: A closed for P B M; B slightly open, teeth together, most
# consonants and EE; C open, EH AE; D wide open, AA; E slightly rounded, AO ER; F puckered, UW OW W;
# G upper teeth on the lower lip, F V; H tongue raised, long L; X idle) and the phones that show them.
RHUBARB: dict[str, tuple[str, ...]] = {
    "A": ("p", "b", "m"),
    "B": ("k", "g", "s", "z", "t", "d", "n", "ng", "th", "dh", "sh", "zh", "ch", "jh", "y", "hh", "iy", "ih"),
    "C": ("eh", "ae", "ah", "ey"),
    "D": ("aa", "ay", "aw"),
    "E": ("ao", "er", "r", "uh", "oy"),
    "F": ("uw", "ow", "w"),
    "G": ("f", "v"),
    "H": ("l",),
    "X": ("sil", "sp"),
}
SHAPES = tuple(RHUBARB)
MOUTH_POINTS = list(range(29))  # lips (0-19) and jaw (20-28); the nostrils hardly move
UPPER, LOWER, LEFT, RIGHT, CHIN = 14, 18, 0, 6, 24
NOSTRILS = slice(29, 34)
CURVES = ("lip_opening", "mouth_width", "protrusion", "jaw_opening")
SIGMA_FLOOR_PX = 0.5  # the classifier's spread at least (a shape seen once has none of its own)


class AnimationError(ValueError):
    """Bad input to the export; the message names the utterance or file."""


def resample(stream: np.ndarray, rate: float, fps: float) -> np.ndarray:
    """A (T, ...) stream at ``rate`` resampled to ``fps`` over the same duration: round(T fps / rate)
    frames at the centres (m + 0.5) / fps."""
    from vsynth.aam.track import downsample

    n = max(1, int(round(len(stream) * fps / rate)))
    if len(stream) == 1:
        return np.repeat(np.asarray(stream, float), n, axis=0)
    return downsample(stream, rate, fps, n)


def mouth_curves(points: np.ndarray, neutral: np.ndarray, iod: float) -> dict[str, np.ndarray]:
    """The four curves of (T, 34, 2) landmarks, against the neutral (34, 2) shape."""
    p = np.asarray(points, float)
    n = np.asarray(neutral, float)

    def width(x):
        return np.linalg.norm(x[..., LEFT, :] - x[..., RIGHT, :], axis=-1)

    def jaw(x):
        return np.linalg.norm(x[..., CHIN, :] - x[..., NOSTRILS, :].mean(-2), axis=-1)

    w, w0 = width(p), width(n)
    return {
        "lip_opening": np.linalg.norm(p[:, UPPER] - p[:, LOWER], axis=-1) / iod,
        "mouth_width": w / iod,
        "protrusion": (w0 - w) / w0,
        "jaw_opening": (jaw(p) - jaw(n)) / iod,
    }


def build_prototypes(points_at_centres: dict[str, list[np.ndarray]], phones: dict[str, tuple[str, ...]] = RHUBARB,
                     name: str = "rhubarb") -> dict:
    """Shape -> mean (34, 2) landmarks over its centre frames; sigma: the pooled deviation (px) of those
    frames' lip and jaw coordinates from their own shape's mean, per coordinate (29, 2), floored.
    ``phones``: the set's shapes (in order) and their phones (Rhubarb's by default)."""
    order = tuple(phones)
    protos, sq, n = {}, np.zeros((len(MOUTH_POINTS), 2)), 0
    for shape in order:
        frames = points_at_centres.get(shape, [])
        if not frames:
            continue
        x = np.stack(frames)
        mean = x.mean(0)
        protos[shape] = {"points": mean.tolist(), "count": len(frames)}
        sq = sq + ((x[:, MOUTH_POINTS] - mean[MOUTH_POINTS]) ** 2).sum(0)
        n += len(frames)
    if not protos:
        raise AnimationError("no training frames at the centre of any phone: no mouth shape can be learnt")
    missing = [s for s in order if s not in protos]
    return {"set": name, "order": list(order), "phones": {s: list(phones[s]) for s in order}, "shapes": protos,
            "missing": missing, "sigma_px": np.maximum(np.sqrt(sq / n), SIGMA_FLOOR_PX).tolist()}


def viseme_weights(points: np.ndarray, prototypes: dict) -> np.ndarray:
    """(T, shapes) weights over the set's shapes (SHAPES for Rhubarb's; rows sum to 1) of (T, 34, 2)
    landmarks; a shape the training set never showed (``prototypes["missing"]``) has weight 0."""
    order = prototypes.get("order", SHAPES)
    p = np.asarray(points, float)[:, MOUTH_POINTS]
    known = [s for s in order if s in prototypes["shapes"]]
    protos = np.stack([np.asarray(prototypes["shapes"][s]["points"], float)[MOUTH_POINTS] for s in known])
    sigma = np.asarray(prototypes["sigma_px"], float)
    z2 = (((p[:, None] - protos[None]) / sigma) ** 2).sum((-1, -2))  # (T, known)
    logits = -0.5 * z2
    logits -= logits.max(1, keepdims=True)
    w = np.zeros((len(p), len(order)))
    w[:, [order.index(s) for s in known]] = np.exp(logits)
    return w / w.sum(1, keepdims=True)


def cues(shapes: list[str], fps: float, min_cue: float) -> list[dict]:
    """Runs of one shape as {start, end, shape} (seconds), covering every frame; a run shorter than
    ``min_cue`` joins the longer of its neighbours (the previous one on a tie)."""
    runs = []
    for i, s in enumerate(shapes):
        if runs and runs[-1][2] == s:
            runs[-1][1] = i + 1
        else:
            runs.append([i, i + 1, s])
    min_frames = min_cue * fps
    changed = True
    while changed and len(runs) > 1:
        changed = False
        for k, (a, b, _) in enumerate(runs):
            if b - a < min_frames:
                prev = runs[k - 1] if k > 0 else None
                nxt = runs[k + 1] if k + 1 < len(runs) else None
                target = prev if nxt is None or (prev is not None and prev[1] - prev[0] >= nxt[1] - nxt[0]) else nxt
                target[0], target[1] = min(target[0], a), max(target[1], b)
                del runs[k]
                merged = []
                for r in runs:  # neighbours of one shape become one run
                    if merged and merged[-1][2] == r[2]:
                        merged[-1][1] = r[1]
                    else:
                        merged.append(r)
                runs = merged
                changed = True
                break
    return [{"start": a / fps, "end": b / fps, "shape": s} for a, b, s in runs]


def export_utterance(utt: str, stream: np.ndarray, rate: float, fps: float, to_points, neutral: np.ndarray,
                     iod: float, prototypes: dict, min_cue: float, unit: str = "IOD") -> dict:
    """Everything exported of one utterance, as the JSON document. Lengths are over ``iod`` px, which is
    called ``unit`` (the inter-ocular distance, or another length where there is none)."""
    if len(stream) == 0:
        raise AnimationError(f"utterance {utt}: empty AAM stream")
    frames = resample(np.asarray(stream, float), rate, fps)
    points = to_points(frames)
    curves = mouth_curves(points, neutral, iod)
    w = viseme_weights(points, prototypes)
    shapes = [SHAPES[i] for i in w.argmax(1)]
    return {
        "utterance": utt,
        "fps": fps,
        "num_frames": len(frames),
        "time": ((np.arange(len(frames)) + 0.5) / fps).tolist(),
        "units": {"landmarks": "px of the speaker background", "lip_opening": unit, "mouth_width": unit,
                  "protrusion": "fraction of the neutral mouth width", "jaw_opening": f"{unit}, from rest"},
        "unit_px": iod,
        "curves": {k: v.tolist() for k, v in curves.items()},
        "landmarks": np.round(points, 3).tolist(),
        "visemes": {"set": "rhubarb", "shapes": list(SHAPES), "weights": np.round(w, 5).tolist(),
                    "shape": shapes, "cues": cues(shapes, fps, min_cue)},
    }


def write_exports(doc: dict, out: Path) -> None:
    """<out>/<utt>.json, <utt>.csv (one row a frame) and <utt>.rhubarb.tsv, each written atomically."""

    utt = doc["utterance"]
    with atomic_write(out / f"{utt}.json") as f:
        json.dump(doc, f)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = ["frame", "time"] + list(CURVES) + [f"viseme_{s}" for s in SHAPES] + ["shape"]
    header += [f"{axis}{i}" for i in range(34) for axis in ("x", "y")]
    writer.writerow(header)
    v = doc["visemes"]
    for m in range(doc["num_frames"]):
        row = [m, f"{doc['time'][m]:.4f}"] + [f"{doc['curves'][c][m]:.5f}" for c in CURVES]
        row += [f"{x:.5f}" for x in v["weights"][m]] + [v["shape"][m]]
        row += [f"{x:.3f}" for pt in doc["landmarks"][m] for x in pt]
        writer.writerow(row)
    with atomic_write(out / f"{utt}.csv") as f:
        f.write(buf.getvalue())
    lines = [f"{c['start']:.2f}\t{c['shape']}" for c in v["cues"]]
    lines.append(f"{v['cues'][-1]['end']:.2f}\tX")  # Rhubarb closes the track at rest
    with atomic_write(out / f"{utt}.rhubarb.tsv") as f:
        f.write("\n".join(lines) + "\n")


def plot_opening(docs: dict[str, dict], png: str | os.PathLike) -> None:
    """The lip-opening curves of one utterance's exports (name -> document), on one time axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3))
    for name, doc in docs.items():
        ax.plot(doc["time"], doc["curves"]["lip_opening"], lw=2 if name == "reference" else 1.2, label=name,
                color="k" if name == "reference" else None)
    first = next(iter(docs.values()))
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"lip opening ({first['units']['lip_opening']})")
    ax.set_title(f"{first['utterance']}: lip opening at {first['fps']:g} fps", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)

"""How far the mouth opens and closes at the phones viewers watch first: the inner-lip aperture over
the mouth width at the centre frames of open vowels, rounded vowels and bilabials, and the share of
bilabials whose lips come near closure. The seed's viewers faulted the HMM for under-articulated mouth
opening; these figures say, for the tracked reference (against dlib on the same video frames) and for
every synthesis (against the reference), whether the mouth opens and closes as the speaker's does.

Points are the 34 of :mod:`vsynth.aam.detect` (dlib's 48-67 are 0-19): the aperture is the distance
from the upper to the lower inner lip at the middle (dlib 62 and 66), the width the distance between
the outer mouth corners (dlib 48 and 54)."""

from __future__ import annotations

import numpy as np

from vsynth.data.ctm import Segment

PHONE_CLASSES = {
    "open vowels": ("aa", "ae", "ay", "aw"),
    "rounded vowels": ("uw", "ow", "ao", "oy", "uh"),
    "bilabials": ("p", "b", "m"),
}
UPPER, LOWER = 12 + 2, 12 + 6  # dlib 62 and 66, the middle of the inner lips
LEFT, RIGHT = 0, 6  # dlib 48 and 54, the outer mouth corners
CLOSURE_RATIO = 0.05  # aperture under 5% of the width (2 px at a 40 px mouth): the lips are closed


def aperture_width(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 34, 2) landmarks -> the inner-lip aperture and the mouth width, each (...)."""
    p = np.asarray(points, float)
    return np.linalg.norm(p[..., UPPER, :] - p[..., LOWER, :], axis=-1), np.linalg.norm(
        p[..., LEFT, :] - p[..., RIGHT, :], axis=-1
    )


def phone_centres(phones: list[Segment], rate: float, num_frames: int) -> dict[str, list[int]]:
    """The frame (at ``rate``) under the centre of each phone of every class, per class."""
    out: dict[str, list[int]] = {name: [] for name in PHONE_CLASSES}
    for seg in phones:
        for name, members in PHONE_CLASSES.items():
            if seg.symbol in members:
                k = int(np.floor(0.5 * (seg.start + seg.end) * rate))
                if 0 <= k < num_frames:
                    out[name].append(k)
    return out


def summarise(apertures: dict[str, list[float]], widths: dict[str, list[float]]) -> dict:
    """Per class: the mean aperture, width and their ratio (mean of the per-frame ratios), the count,
    and the share near closure."""
    out = {}
    for name in PHONE_CLASSES:
        a, w = np.array(apertures.get(name, []), float), np.array(widths.get(name, []), float)
        if not len(a):
            out[name] = {"count": 0}
            continue
        ratio = a / np.maximum(w, 1e-9)
        out[name] = {
            "count": int(len(a)),
            "aperture_px": float(a.mean()),
            "width_px": float(w.mean()),
            "ratio": float(ratio.mean()),
            "closed_share": float((ratio < CLOSURE_RATIO).mean()),
        }
    return out


def articulation(streams: dict[str, np.ndarray], phones: dict[str, list[Segment]], rate: float, to_points=None) -> dict:
    """Articulation of streams (utterance -> (T, ...) at ``rate``) at the phone centres: landmark
    streams (T, 34, 2), or any frames that ``to_points`` turns into landmarks, which is then called on
    the centre frames only (AAM vectors are decoded for the frames measured, not for the whole stream)."""
    apertures: dict[str, list[float]] = {n: [] for n in PHONE_CLASSES}
    widths: dict[str, list[float]] = {n: [] for n in PHONE_CLASSES}
    for utt, stream in streams.items():
        if utt not in phones:
            continue
        centres = phone_centres(phones[utt], rate, len(stream))
        frames = [k for ks in centres.values() for k in ks]
        if not frames:
            continue
        picked = np.asarray(stream)[frames]
        a, w = aperture_width(to_points(picked) if to_points else picked)
        at = {k: i for i, k in enumerate(frames)}
        for name, ks in centres.items():
            apertures[name] += [float(a[at[k]]) for k in ks]
            widths[name] += [float(w[at[k]]) for k in ks]
    return summarise(apertures, widths)


def table_lines(rows: dict[str, dict], first_column: str = "stream") -> list[str]:
    """A markdown table: per row, the aperture/width ratio of each class (with the mean aperture), and
    the share of bilabials near closure."""
    names = list(PHONE_CLASSES)
    head = f"| {first_column} | " + " | ".join(f"{n}: aperture / width (aperture px)" for n in names)
    lines = [head + f" | bilabials closed (aperture < {100 * CLOSURE_RATIO:g}% of width) | phone centres |"]
    lines.append("|---" * (len(names) + 3) + "|")
    for label, figures in rows.items():
        cells = []
        for n in names:
            f = figures.get(n, {})
            cells.append(f"{f['ratio']:.3f} ({f['aperture_px']:.2f})" if f.get("count") else "-")
        b = figures.get("bilabials", {})
        closed = f"{100 * b['closed_share']:.0f}%" if b.get("count") else "-"
        counts = " / ".join(str(figures.get(n, {}).get("count", 0)) for n in names)
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {closed} | {counts} |")
    return lines

"""Scoring text-only synthesis: its timing is its own, so it is warped onto the reference time axis
before it is compared frame by frame. The warp is piecewise linear through the phone boundaries:
the two phone sequences (pauses left out) are matched by edit distance, and the start and end of
each matched phone, with both utterances' ends, are the anchors (synthesis time -> reference time)."""

from __future__ import annotations

import numpy as np

from vsynth.align.evaluate import edit_alignment
from vsynth.data.ctm import Segment
from vsynth.phones import SHORT_PAUSE


def match(a: list[str], b: list[str]) -> list[tuple[int, int]]:
    """Index pairs of the symbols a minimum-edit-distance alignment of ``a`` and ``b`` matches."""
    return edit_alignment(a, b)[1]


def anchors(
    hyp: list[Segment], ref: list[Segment], hyp_end: float, ref_end: float, phones: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(synthesis times, reference times), both strictly increasing, from 0 to each end; with
    ``phones`` false only the ends (one linear stretch)."""
    h = [s for s in hyp if s.symbol != SHORT_PAUSE]
    r = [s for s in ref if s.symbol != SHORT_PAUSE]
    pts = [(0.0, 0.0)]
    for i, j in match([s.symbol for s in h], [s.symbol for s in r]) if phones else []:
        pts += [(h[i].start, r[j].start), (h[i].end, r[j].end)]
    pts.append((hyp_end, ref_end))
    xs, ys = [0.0], [0.0]
    for x, y in sorted(pts)[1:]:
        if x > xs[-1] + 1e-9 and y > ys[-1] + 1e-9:
            xs.append(x)
            ys.append(y)
    return np.array(xs), np.array(ys)


def warp(
    feats: np.ndarray, hyp: list[Segment], ref: list[Segment], num_ref_frames: int, rate: float, phones: bool = True
) -> np.ndarray:
    """``feats`` (synthesis frames at ``rate``) resampled at each of the reference's frames."""
    xs, ys = anchors(hyp, ref, len(feats) / rate, num_ref_frames / rate, phones)
    t_ref = (np.arange(num_ref_frames) + 0.5) / rate
    t_hyp = np.interp(t_ref, ys, xs) * rate - 0.5
    src = np.arange(len(feats))
    return np.stack([np.interp(t_hyp, src, feats[:, k]) for k in range(feats.shape[1])], axis=1).astype(feats.dtype)

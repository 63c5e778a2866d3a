"""Scoring recognised words and phones against a transcript and its forced alignment.

- word error rate (and phone error rate): Levenshtein distance over the reference length;
- phone boundary agreement: the recognised and the reference phone sequences (silences and pauses
  left out) are aligned by edit distance, and for each phone found in both (a hit of the alignment)
  its start and end are compared: mean absolute difference, and the share within a tolerance.
"""

from __future__ import annotations

import numpy as np

from vsynth.data.ctm import Segment
from vsynth.phones import SHORT_PAUSE, SILENCE


def edit_alignment(ref: list[str], hyp: list[str]) -> tuple[int, list[tuple[int, int]]]:
    """(edit distance, hits as (ref index, hyp index) pairs) of a minimum-edit alignment; on ties the
    backtrace prefers a hit, then a substitution, so that equal sequences align one to one."""
    n, m = len(ref), len(hyp)
    d = np.zeros((n + 1, m + 1), dtype=np.int64)
    d[:, 0] = np.arange(n + 1)
    d[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i, j] = min(d[i - 1, j] + 1, d[i, j - 1] + 1, d[i - 1, j - 1] + (ref[i - 1] != hyp[j - 1]))
    hits = []
    i, j = n, m
    while i > 0 and j > 0:
        if d[i, j] == d[i - 1, j - 1] + (ref[i - 1] != hyp[j - 1]):
            if ref[i - 1] == hyp[j - 1]:
                hits.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif d[i, j] == d[i - 1, j] + 1:
            i -= 1
        else:
            j -= 1
    return int(d[n, m]), hits[::-1]


def error_rate(refs: dict[str, list[str]], hyps: dict[str, list[str]]) -> dict:
    """Corpus error rate of ``hyps`` against ``refs`` over the utterances of ``refs``; a missing
    hypothesis counts as all deletions."""
    errors = total = 0
    for utt, ref in refs.items():
        errors += edit_alignment(ref, hyps.get(utt, []))[0]
        total += len(ref)
    return {"errors": errors, "reference": total, "rate": errors / total if total else float("nan")}


def _speech(segs: list[Segment]) -> list[Segment]:
    return [s for s in segs if s.symbol not in (SILENCE, SHORT_PAUSE)]


def phone_boundary_agreement(
    ref: dict[str, list[Segment]], hyp: dict[str, list[Segment]], tolerance_s: float = 0.04
) -> dict:
    """Start and end of each phone found in both sequences, compared (see the module doc)."""
    diffs: list[float] = []
    matched = total = 0
    for utt, r in ref.items():
        r = _speech(r)
        h = _speech(hyp.get(utt, []))
        total += len(r)
        _, hits = edit_alignment([s.symbol for s in r], [s.symbol for s in h])
        matched += len(hits)
        for i, j in hits:
            diffs += [abs(r[i].start - h[j].start), abs(r[i].end - h[j].end)]
    d = np.asarray(diffs)
    return {
        "phones": total,
        "matched": matched,
        "matched_share": matched / total if total else float("nan"),
        "boundaries": int(d.size),
        "mean_abs_diff_ms": float(d.mean() * 1000) if d.size else float("nan"),
        "within_tolerance": float((d <= tolerance_s + 1e-9).mean()) if d.size else float("nan"),
        "tolerance_ms": tolerance_s * 1000,
    }

"""Per-viewer quality flags of a viewing test, from the votes as the store exports them. A flagged
viewer is left out of the headline results (the analysis reports them with and without):

- ``failed-check``: an attention check failed: the A/B test's real recording not chosen, the
  intelligibility test's clean real face with neither keyword right, the MOS test's hidden real
  recording rated Poor or Bad;
- ``too-fast``: an answer sooner after the trial was shown than the stimulus lasts, or a median
  decision time (from the play-through to the answer) under FAST_S;
- ``one-sided``: answers that do not depend on the stimulus: an A/B viewer who picks one side far
  more than chance allows (two-sided binomial p < ONE_SIDED_P, at least MIN_ANSWERS decided), a MOS
  viewer who gives one rating throughout, an intelligibility viewer who gives one answer in at least
  90% of trials;
- ``burst``: one of BURST_N or more viewers that one client (the keyed hash of its address) started
  within BURST_WINDOW_S: a script, or a room of people behind one address (a lab session: keep them
  with the analysis's ``--keep-flagged``, and say so).

Rows without timestamps or clients (hand-made ones) get only the flags their columns allow."""

from __future__ import annotations

import bisect
from collections import Counter, defaultdict
from datetime import datetime

from scipy.stats import binomtest

FAST_S = 0.3
ONE_SIDED_P = 0.002
MIN_ANSWERS = 8
BURST_N = 5
BURST_WINDOW_S = 600.0
FLAGS = ("failed-check", "too-fast", "one-sided", "burst")


def _t(x) -> float | None:
    if not x:
        return None
    return datetime.fromisoformat(str(x)).timestamp()


def failed_check(r: dict, mode: str, reference: str) -> bool | None:
    """Whether a row is a failed attention check (None: not a check)."""
    if mode == "mos":
        if r["chosen"] != reference:
            return None
        return int(r["choice"]) <= 2
    if r["kind"] != "attention":
        return None
    if mode == "intelligibility":
        return not r.get("correct")
    return r["chosen"] != reference


def flags(rows: list[dict], mode: str = "ab", reference: str = "reference") -> dict[str, list[str]]:
    """viewer -> the flags they earned (only flagged viewers appear)."""
    by_viewer: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_viewer[str(r["viewer"])].append(r)
    out: dict[str, set] = defaultdict(set)
    for v, rs in by_viewer.items():
        if any(failed_check(r, mode, reference) for r in rs):
            out[v].add("failed-check")
        decisions = []
        for r in rs:
            shown, voted, through = _t(r.get("first_shown_at")), _t(r.get("voted_at")), _t(r.get("played_through_at"))
            dur = r.get("duration")
            if shown is not None and voted is not None and dur and voted - shown < float(dur) * 0.9:
                out[v].add("too-fast")
            if voted is not None:
                start = through if through is not None else shown
                if start is not None:
                    decisions.append(voted - start)
        if decisions and sorted(decisions)[len(decisions) // 2] < FAST_S:
            out[v].add("too-fast")
        tests = [r for r in rs if r["kind"] == "test"]
        if mode == "ab":
            sides = [r["choice"] for r in tests if r["choice"] in ("left", "right")]
            if len(sides) >= MIN_ANSWERS:
                k = sides.count("left")
                if binomtest(k, len(sides), 0.5).pvalue < ONE_SIDED_P:
                    out[v].add("one-sided")
        elif len(tests) >= MIN_ANSWERS:
            top = Counter(r["choice"] for r in tests).most_common(1)[0][1]
            if (mode == "mos" and top == len(tests)) or (mode == "intelligibility" and top >= 0.9 * len(tests)):
                out[v].add("one-sided")
    # bursts: the viewers' creation times per client
    created: dict[str, list[tuple[float, str]]] = defaultdict(list)
    for v, rs in by_viewer.items():
        c, t = rs[0].get("client"), _t(rs[0].get("viewer_created_at"))
        if c and t is not None:
            created[c].append((t, v))
    for items in created.values():
        items.sort()
        times = [t for t, _ in items]
        for i in range(len(items)):  # every window of BURST_WINDOW_S from a creation on
            j = bisect.bisect_right(times, times[i] + BURST_WINDOW_S)
            if j - i >= BURST_N:
                for _, v in items[i:j]:
                    out[v].add("burst")
    return {v: sorted(f, key=FLAGS.index) for v, f in out.items() if f}


def summary(flagged: dict[str, list[str]], viewers: int) -> dict:
    counts = {f: sum(f in fs for fs in flagged.values()) for f in FLAGS}
    return {"viewers": viewers, "flagged": len(flagged), "counts": counts, "per_viewer": flagged}

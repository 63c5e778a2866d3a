"""Hidden semi-Markov model inference over a left-to-right chain of states (numba kernels).

An utterance is a chain of S states (five per phone), each with an explicit Gaussian duration and a
window of frames ``[lo[s], hi[s])`` it may occupy (the phone's aligned frames widened by a margin,
or the whole utterance). State ``s`` occupies a run of frames ``[b, e)`` with ``lo[s] <= b < e <=
hi[s]``; state 0 starts at frame 0 and state S-1 ends at frame T. Output log densities come in
per-state blocks: ``logb[off[s] + t - lo[s]]`` is the log density of frame ``t`` in state ``s``.

With ``alpha[s](e)``, the log probability of the frames before ``e`` with state ``s`` ending at ``e``,
and ``beta[s](e)``, that of the frames from ``e`` on given that::

    alpha[s](e) = logsum_b alpha[s-1](b) + logp_s(e - b) + sum_{b <= t < e} logb_s(t)
    beta[s](e)  = logsum_e' logp_{s+1}(e' - e) + sum_{e <= t < e'} logb_{s+1}(t) + beta[s+1](e')

and the posterior of state ``s`` running over ``[b, e)`` is ``alpha[s-1](b) + logp_s(e-b) + ...
+ beta[s](e) - log P``. From it come the frame occupancies and the expected state durations.
``duration_logpdf`` is the Gaussian density at an integer duration (as HTS evaluates it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NEG = -1.0e300


@njit(cache=True, inline="always")
def _logsum(buf, k, top):
    """log sum exp of buf[:k], whose largest value is top."""
    acc = 0.0
    for j in range(k):
        acc += math.exp(buf[j] - top)
    return top + math.log(acc)


@njit(cache=True, inline="always")
def duration_logpdf(d, mean, var):
    return -0.5 * (math.log(2.0 * math.pi * var) + (d - mean) * (d - mean) / var)


@njit(cache=True)
def _cumulative(logb, off, lo, hi):
    """Per-state prefix sums of the log densities: cum[off[s] + s + k] = sum of the first k frames."""
    n = len(lo)
    cum = np.zeros(len(logb) + n)
    for s in range(n):
        base = off[s] + s
        acc = 0.0
        cum[base] = 0.0
        for k in range(hi[s] - lo[s]):
            acc += logb[off[s] + k]
            cum[base + k + 1] = acc
    return cum


@njit(cache=True)
def _seg(cum, off, lo, s, b, e):
    base = off[s] + s - lo[s]
    return cum[base + e] - cum[base + b]


@njit(cache=True)
def _alpha_at(alpha, off, lo, hi, s, e):
    """alpha[s](e), or NEG outside state s's window (alpha[-1] is 0 at frame 0 only)."""
    if s < 0:
        return 0.0 if e == 0 else NEG
    if e <= lo[s] or e > hi[s]:
        return NEG
    return alpha[off[s] + s + e - lo[s]]


@njit(cache=True, inline="always")
def _starts(off, lo, hi, s):
    """The frames state s may start at (first, last) and where alpha[s-1] lies: state s starts where
    state s-1 ends, inside both windows; state 0 starts at frame 0."""
    if s == 0:
        return 0, 0 if lo[0] == 0 else -1, 0
    return max(lo[s], lo[s - 1] + 1), min(hi[s] - 1, hi[s - 1]), off[s - 1] + s - 1 - lo[s - 1]


@njit(cache=True)
def _duration_table(off, lo, hi, dmean, dvar):
    """dur[off[s] + s + d] = log p_s(d) for d = 1 .. hi[s] - lo[s]."""
    n = len(lo)
    dur = np.full(off[n - 1] + hi[n - 1] - lo[n - 1] + n, NEG)
    for s in range(n):
        for d in range(1, hi[s] - lo[s] + 1):
            dur[off[s] + s + d] = duration_logpdf(d, dmean[s], dvar[s])
    return dur


@njit(cache=True)
def forward_backward(logb, off, lo, hi, num_frames, dmean, dvar):
    """Returns (log P, gamma, expected duration, expected squared duration): gamma has logb's
    layout (the occupancy of each state at each frame of its window); log P is NEG where no
    segmentation fits the windows."""
    n = len(lo)
    cum = _cumulative(logb, off, lo, hi)
    dur = _duration_table(off, lo, hi, dmean, dvar)
    size = len(logb) + n  # per state, end frames lo..hi (index e - lo)
    alpha = np.full(size, NEG)
    width = 0
    for s in range(n):
        width = max(width, hi[s] - lo[s])
    buf = np.empty(width + 1)
    for s in range(n):
        base = off[s] + s - lo[s]
        dbase = off[s] + s
        b_lo, b_hi, pbase = _starts(off, lo, hi, s)
        for e in range(lo[s] + 1, hi[s] + 1):
            top = NEG
            k = 0
            for b in range(b_lo, min(e - 1, b_hi) + 1):
                a = alpha[pbase + b] if s > 0 else 0.0
                if a <= NEG:
                    continue
                x = a + dur[dbase + e - b] + cum[base + e] - cum[base + b]
                buf[k] = x
                k += 1
                if x > top:
                    top = x
            if k:
                alpha[base + e] = _logsum(buf, k, top)
    logp = _alpha_at(alpha, off, lo, hi, n - 1, num_frames)
    gamma = np.zeros(len(logb))
    ed = np.zeros(n)
    ed2 = np.zeros(n)
    if logp <= NEG:
        return NEG, gamma, ed, ed2
    beta = np.full(size, NEG)
    beta[off[n - 1] + n - 1 + num_frames - lo[n - 1]] = 0.0
    for s in range(n - 2, -1, -1):
        base = off[s] + s - lo[s]
        nb = off[s + 1] + s + 1 - lo[s + 1]
        dbase = off[s + 1] + s + 1
        for e in range(max(lo[s] + 1, lo[s + 1]), hi[s] + 1):
            top = NEG
            k = 0
            for e2 in range(e + 1, hi[s + 1] + 1):
                bt = beta[nb + e2]
                if bt <= NEG:
                    continue
                x = dur[dbase + e2 - e] + cum[nb + e2] - cum[nb + e] + bt
                buf[k] = x
                k += 1
                if x > top:
                    top = x
            if k:
                beta[base + e] = _logsum(buf, k, top)
    diff = np.zeros(len(logb) + n)
    for s in range(n):
        base = off[s] + s - lo[s]
        dbase = off[s] + s
        b_lo, b_hi, pbase = _starts(off, lo, hi, s)
        for e in range(lo[s] + 1, hi[s] + 1):
            bt = beta[base + e]
            if bt <= NEG:
                continue
            for b in range(b_lo, min(e - 1, b_hi) + 1):
                a = alpha[pbase + b] if s > 0 else 0.0
                if a <= NEG:
                    continue
                d = e - b
                x = a + dur[dbase + d] + cum[base + e] - cum[base + b] + bt - logp
                if x < -700.0:
                    continue
                p = math.exp(x)
                diff[base + b] += p  # occupancy +p over frames b..e-1
                diff[base + e] -= p
                ed[s] += p * d
                ed2[s] += p * d * d
    for s in range(n):
        base = off[s] + s - lo[s]
        acc = 0.0
        for t in range(lo[s], hi[s]):
            acc += diff[base + t]
            gamma[off[s] + t - lo[s]] = acc
    return logp, gamma, ed, ed2


@njit(cache=True)
def viterbi(logb, off, lo, hi, num_frames, dmean, dvar):
    """Returns (log P of the best segmentation, the end frame of each state); NEG where none fits."""
    n = len(lo)
    cum = _cumulative(logb, off, lo, hi)
    size = len(logb) + n
    delta = np.full(size, NEG)
    back = np.zeros(size, np.int64)
    for s in range(n):
        base = off[s] + s - lo[s]
        b_lo, b_hi, pbase = _starts(off, lo, hi, s)
        for e in range(lo[s] + 1, hi[s] + 1):
            best = NEG
            arg = -1
            for b in range(b_lo, min(e - 1, b_hi) + 1):
                a = delta[pbase + b] if s > 0 else 0.0
                if a <= NEG:
                    continue
                x = a + duration_logpdf(e - b, dmean[s], dvar[s]) + _seg(cum, off, lo, s, b, e)
                if x > best:
                    best = x
                    arg = b
            delta[base + e] = best
            back[base + e] = arg
    ends = np.zeros(n, np.int64)
    logp = _alpha_at(delta, off, lo, hi, n - 1, num_frames)
    if logp <= NEG:
        return NEG, ends
    e = num_frames
    for s in range(n - 1, -1, -1):
        ends[s] = e
        e = back[off[s] + s - lo[s] + e]
    return logp, ends


def gaussian_logpdf(x: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Log density of each row of x (T, D) under each diagonal Gaussian (K, D): (K, T)."""
    prec = 1.0 / var
    const = -0.5 * (x.shape[1] * math.log(2.0 * math.pi) + np.log(var).sum(1))
    quad = (x * x) @ prec.T - 2.0 * x @ (mean * prec).T + ((mean * mean) * prec).sum(1)[None, :]
    return (const[None, :] - 0.5 * quad).T

"""The Cohen–Massaro dominance model of coarticulation (Cohen & Massaro 1993).

Each phone occurrence i, centred at c_i, pulls every articulatory parameter towards its phone's target
T_p with the dominance

    D_i(t) = alpha_g * exp(-theta_g * |t - c_i| ** c_g),

theta_g = theta_before_g before the centre and theta_after_g after it; the trajectory is the
dominance-weighted mean of the targets, y(t) = sum_i D_i(t) T_p(i) / sum_i D_i(t). Here the targets
belong to each *phone* (one per AAM coefficient) and the four dominance parameters to each *phone
class* (``conf/dominance.yaml``): a class's phones move the same articulators and resist their
neighbours alike, and 41 phones x 4 parameters would be too many dimensions for emcee's ensemble
sampler to mix in a stage's budget. Times are in seconds, so theta is in s^-c. alpha is relative:
the trajectory does not change when every alpha is scaled by the same factor, so the first class's
alpha (silence) is fixed at 1.

For fixed dominance parameters the trajectory is linear in the targets, y = A T with A (frames x
phones) the normalised dominance weights, so the targets are solved in closed form (least squares, a
ridge of ``ridge`` times the mean diagonal for phones barely seen) and the marginal likelihood of the
dominance parameters, the targets integrated out under a flat prior and each coefficient's noise
variance under a Jeffreys prior, is

    log p(Y | d) = -K/2 log det(A'A) - (N - P)/2 sum_k log RSS_k(d) + const

(N frames, P phones seen, K coefficients, RSS_k the least-squares residual of coefficient k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsynth.data.ctm import Segment
from vsynth.phones import PHONES

PARAMS = ("alpha", "theta_before", "theta_after", "c")


class DominanceError(ValueError):
    """Bad input or a fit that cannot go on; the message names the utterance, phone or parameters."""


@dataclass
class DominanceConfig:
    """conf/dominance.yaml states and documents every value."""

    RANGES = {
        "frame_rate": "(0, inf)", "window": "(0, inf)", "fit_coefficients": "[1, inf)",
        "fit_utterances": "[1, inf)", "fit_stride": "[1, inf)", "walkers": "[2, inf)", "steps": "[1, inf)",
        "burn": "[0, inf)", "ridge": "[0, inf)", "log_alpha_sd": "(0, inf)", "log_theta_mean": "(-inf, inf)",
        "log_theta_sd": "(0, inf)", "c_min": "(0, inf)", "c_max": "(0, inf)", "min_share": "(0, 1]",
    }

    classes: dict[str, list[str]]
    window: float
    fit_coefficients: int
    fit_utterances: int
    fit_stride: int
    walkers: int
    steps: int
    burn: int
    ridge: float
    log_alpha_sd: float
    log_theta_mean: float
    log_theta_sd: float
    c_min: float
    c_max: float
    seed: int
    min_share: float = 0.95
    frame_rate: float | None = None  # the training data's AAM stream rate (set at training)


def load_dominance_config(path, phones: list[str] | None = None) -> DominanceConfig:
    """The config of ``path``; its classes must partition ``phones`` (vsynth's 41 by default)."""
    from vsynth.utils.config import load_dataclass

    c = load_dataclass(DominanceConfig, path, error=DominanceError)
    phones = list(PHONES if phones is None else phones)
    seen: dict[str, str] = {}
    for name, members in c.classes.items():
        for p in members:
            if p in seen:
                raise DominanceError(f"{path}: phone '{p}' is in classes {seen[p]} and {name}")
            if p not in phones:
                raise DominanceError(f"{path}: class {name}: '{p}' is not a phone of conf/phones.txt")
            seen[p] = name
    missing = [p for p in phones if p not in seen]
    if missing:
        raise DominanceError(f"{path}: phone(s) in no class: {' '.join(missing)}")
    if c.burn >= c.steps:
        raise DominanceError(f"{path}: burn ({c.burn}) must be smaller than steps ({c.steps})")
    if c.walkers < 2 * (4 * len(c.classes) - 1):
        raise DominanceError(
            f"{path}: emcee needs at least twice as many walkers as parameters: "
            f"{c.walkers} < 2 x {4 * len(c.classes) - 1}"
        )
    if not c.c_min < c.c_max:
        raise DominanceError(f"{path}: need c_min < c_max, got {c.c_min} and {c.c_max}")
    return c


@dataclass
class Utterance:
    """One utterance's phones (seconds) and, for training, its AAM frames at ``frame_rate``."""

    utt: str
    phones: list[Segment]
    feats: np.ndarray | None = None


@dataclass
class Pairs:
    """Every (frame, phone occurrence) pair within the dominance window, grouped by frame: the design
    of A for any dominance parameters. ``frame`` indexes the rows (sorted), ``column`` the phone of the
    occurrence, ``group`` its class, ``tau`` the frame time minus the occurrence's centre (s)."""

    frame: np.ndarray
    column: np.ndarray
    group: np.ndarray
    tau: np.ndarray
    num_frames: int
    starts: np.ndarray  # index of each frame's first pair (np.add.reduceat's indices)
    log_abs: np.ndarray | None = None  # log |tau|, cached by the likelihood's kernel


def frame_times(num_frames: int, rate: float, stride: int = 1) -> np.ndarray:
    """The centre times of frames 0, stride, 2 * stride, ... of a stream at ``rate``."""
    return (np.arange(0, num_frames, stride) + 0.5) / rate


def make_pairs(
    utts: list[Utterance], rate: float, window: float, phone_index: dict[str, int], class_of: dict[str, int],
    stride: int = 1, num_frames: dict[str, int] | None = None,
) -> Pairs:
    """The pairs of ``utts`` (every ``stride``-th frame; ``num_frames`` per utterance, else the
    frames of its feats, else up to its last phone's end). A phone's own frames always pair with it,
    whatever the window, so that every frame has a dominant phone."""
    frames, columns, groups, taus = [], [], [], []
    offset = 0
    for u in utts:
        if num_frames and u.utt in num_frames:
            n = num_frames[u.utt]
        elif u.feats is not None:
            n = len(u.feats)
        else:
            n = int(round(u.phones[-1].end * rate))
        t = frame_times(n, rate, stride)
        for seg in u.phones:
            if seg.symbol not in phone_index:
                raise DominanceError(f"utterance {u.utt}: phone '{seg.symbol}' is not in the model's phone set")
            centre = 0.5 * (seg.start + seg.end)
            near = np.abs(t - centre) <= window
            inside = (t >= seg.start) & (t < seg.end)
            idx = np.flatnonzero(near | inside)
            frames.append(idx + offset)
            columns.append(np.full(len(idx), phone_index[seg.symbol]))
            groups.append(np.full(len(idx), class_of[seg.symbol]))
            taus.append(t[idx] - centre)
        covered = np.zeros(len(t), bool)
        for f in frames[len(frames) - len(u.phones):]:
            covered[f - offset] = True
        if not covered.all():
            k = int(np.flatnonzero(~covered)[0]) * stride
            raise DominanceError(f"utterance {u.utt}: frame {k} lies outside every phone and window")
        offset += len(t)
    frame = np.concatenate(frames) if frames else np.zeros(0, int)
    order = np.argsort(frame, kind="stable")
    frame = frame[order]
    starts = np.searchsorted(frame, np.arange(offset))
    return Pairs(
        frame, np.concatenate(columns)[order], np.concatenate(groups)[order], np.concatenate(taus)[order],
        offset, starts,
    )


def unpack(theta: np.ndarray, num_classes: int) -> np.ndarray:
    """Sampler vector -> (classes, 4) natural parameters (alpha, theta_before, theta_after, c). The
    vector holds log alpha of classes 1.. (class 0's is 0), then log theta_before, log theta_after and
    c of every class."""
    theta = np.asarray(theta, float)
    g = num_classes
    out = np.empty((g, 4))
    out[0, 0] = 1.0
    out[1:, 0] = np.exp(theta[: g - 1])
    out[:, 1] = np.exp(theta[g - 1 : 2 * g - 1])
    out[:, 2] = np.exp(theta[2 * g - 1 : 3 * g - 1])
    out[:, 3] = theta[3 * g - 1 : 4 * g - 1]
    return out


def pack(params: np.ndarray) -> np.ndarray:
    """The inverse of :func:`unpack` (class 0's alpha must be 1)."""
    p = np.asarray(params, float)
    return np.concatenate([np.log(p[1:, 0]), np.log(p[:, 1]), np.log(p[:, 2]), p[:, 3]])


def weights(pairs: Pairs, params: np.ndarray) -> np.ndarray:
    """The normalised dominance of every pair: each frame's pairs sum to 1. Computed in the log domain
    (each frame's largest log dominance subtracted), so that far, steep dominances do not underflow."""
    p = np.asarray(params, float)[pairs.group]
    rate = np.where(pairs.tau < 0, p[:, 1], p[:, 2])
    with np.errstate(divide="ignore"):
        log_abs = np.log(np.abs(pairs.tau))
    log_d = np.log(p[:, 0]) - rate * np.exp(p[:, 3] * log_abs)
    top = np.maximum.reduceat(log_d, pairs.starts) if len(log_d) else log_d
    w = np.exp(log_d - top[pairs.frame])
    return w / np.add.reduceat(w, pairs.starts)[pairs.frame]


def design(pairs: Pairs, params: np.ndarray, num_phones: int):
    """A (frames x phones), sparse: the normalised dominance summed per phone."""
    from scipy.sparse import csr_matrix

    a = csr_matrix((weights(pairs, params), (pairs.frame, pairs.column)), shape=(pairs.num_frames, num_phones))
    a.sum_duplicates()
    return a


def normal_equations(a, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A'A (dense) and A'Y."""
    return np.asarray((a.T @ a).todense()), np.asarray(a.T @ y)


_KERNEL = None


def _kernel():
    """A numba kernel: the normalised weights, A'A and A'Y in one pass over the pairs (frame by frame),
    without forming A. The same arithmetic as :func:`weights` and :func:`normal_equations`."""
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        @njit(cache=True)
        def kernel(starts, num_pairs, column, group, tau, log_abs, params, y, num_phones):
            ata = np.zeros((num_phones, num_phones))
            aty = np.zeros((num_phones, y.shape[1]))
            w = np.empty(num_pairs)
            for f in range(len(starts)):
                lo = starts[f]
                hi = starts[f + 1] if f + 1 < len(starts) else num_pairs
                top = -np.inf
                for k in range(lo, hi):
                    g = group[k]
                    rate = params[g, 1] if tau[k] < 0 else params[g, 2]
                    w[k] = np.log(params[g, 0]) - rate * np.exp(params[g, 3] * log_abs[k])
                    if w[k] > top:
                        top = w[k]
                total = 0.0
                for k in range(lo, hi):
                    w[k] = np.exp(w[k] - top)
                    total += w[k]
                for k in range(lo, hi):
                    w[k] /= total
                for k in range(lo, hi):
                    ck = column[k]
                    for j in range(y.shape[1]):
                        aty[ck, j] += w[k] * y[f, j]
                    for m in range(lo, hi):
                        ata[ck, column[m]] += w[k] * w[m]
            return ata, aty

        _KERNEL = kernel
    return _KERNEL


def normal_equations_of(pairs: Pairs, params: np.ndarray, y: np.ndarray, num_phones: int):
    """A'A and A'Y of the pairs for dominance ``params``, by the numba kernel (the likelihood's path)."""
    if pairs.log_abs is None:
        with np.errstate(divide="ignore"):
            pairs.log_abs = np.log(np.abs(pairs.tau))
    return _kernel()(
        pairs.starts, len(pairs.frame), pairs.column, pairs.group, pairs.tau, pairs.log_abs,
        np.ascontiguousarray(params, dtype=float), np.ascontiguousarray(y, dtype=float), num_phones,
    )


def _ridged(ata: np.ndarray, seen: np.ndarray, ridge: float) -> np.ndarray:
    m = ata[np.ix_(seen, seen)]
    if ridge > 0:
        m = m + ridge * np.mean(np.diag(m)) * np.eye(len(m))
    return m


def solve_targets(ata: np.ndarray, aty: np.ndarray, ridge: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares targets (phones x K) of the seen phones (a column with any weight); the others
    are NaN. Returns (targets, seen mask)."""
    seen = np.diag(ata) > 0
    out = np.full((len(ata), aty.shape[1]), np.nan)
    out[seen] = np.linalg.solve(_ridged(ata, seen, ridge), aty[seen])
    return out, seen


def log_marginal(pairs: Pairs, params: np.ndarray, y: np.ndarray, num_phones: int, ridge: float,
                 yty: np.ndarray | None = None) -> float:
    """log p(Y | dominance parameters) up to a constant (the module's docstring gives the formula).
    RSS_k = y_k'y_k - 2 t_k'A'y_k + t_k'A'A t_k, exact for the (ridged) solution t_k."""
    ata, aty = normal_equations_of(pairs, params, y, num_phones)
    seen = np.diag(ata) > 0
    m = _ridged(ata, seen, ridge)
    sign, logdet = np.linalg.slogdet(m)
    if sign <= 0:
        return -np.inf
    t = np.linalg.solve(m, aty[seen])
    a = ata[np.ix_(seen, seen)]
    yty = (y**2).sum(0) if yty is None else yty
    rss = yty - 2 * (t * aty[seen]).sum(0) + (t * (a @ t)).sum(0)
    n, k, p = len(y), y.shape[1], int(seen.sum())
    floor = 1e-12 * yty + 1e-300
    return float(-0.5 * k * logdet - 0.5 * (n - p) * np.log(np.maximum(rss, floor)).sum())


def class_fallback(targets: np.ndarray, seen: np.ndarray, phones: list[str], class_of: dict[str, int],
                   class_names: list[str]) -> tuple[np.ndarray, dict[str, str]]:
    """Targets of unseen phones: the mean target of their class's seen phones (else of every seen
    phone). Returns the completed targets and, per phone filled in, a line that says so."""
    out = targets.copy()
    notes = {}
    for j, p in enumerate(phones):
        if seen[j]:
            continue
        mates = [i for i, q in enumerate(phones) if seen[i] and class_of[q] == class_of[p]]
        if mates:
            out[j] = targets[mates].mean(0)
            notes[p] = (
                f"phone '{p}' has no training data: its target is the mean of class "
                f"{class_names[class_of[p]]}'s ({' '.join(phones[i] for i in mates)})"
            )
        else:
            out[j] = targets[seen].mean(0)
            notes[p] = (
                f"phone '{p}' has no training data, nor has its class {class_names[class_of[p]]}: "
                "its target is the mean of every phone's"
            )
    return out, notes


def synthesise(pairs: Pairs, params: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The trajectory (frames x K) of the pairs' frames: A T."""
    return design(pairs, params, len(targets)) @ targets


def dominance_curve(tau: np.ndarray, params_row: np.ndarray) -> np.ndarray:
    """D(tau) of one class (unnormalised), tau in seconds from the centre."""
    alpha, before, after, c = params_row
    return alpha * np.exp(-np.where(tau < 0, before, after) * np.abs(tau) ** c)

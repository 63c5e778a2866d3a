"""Maximum-likelihood parameter generation (Tokuda et al. 2000) for static + delta + delta-delta
means with diagonal variances: per dimension, solve (W' P W) c = W' P mu (a banded system; the
bands of all dimensions are built at once, each system solved by LAPACK's banded Cholesky).
The deltas of the first and last frames get a huge variance (zero precision): their windows reach
past the utterance."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solveh_banded

if TYPE_CHECKING:  # scipy.sparse (0.14 s to import) only where a system is built as a matrix
    from scipy import sparse

from vsynth.features.outputs import DELTA_WINDOWS


def banded_normal_equations(means: np.ndarray, variances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The MLPG systems A_j c_j = b_j of all static dimensions j at once, A_j = sum_k W_k' P_kj W_k and
    b_j = sum_k W_k' P_kj mu_kj over the static, delta and delta-delta windows k (W_k[t, t + o] =
    w_k[o] for o in -1, 0, 1, the taps that fall off the utterance dropped). Returns (bands, b):
    bands (D, 3, T) in the upper form of scipy's solveh_banded (bands[j, 2 - m, m:] = diag(A_j, m)),
    b (T, D). A handful of whole-array operations, however many dimensions."""
    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    var = np.broadcast_to(np.asarray(variances, np.float64), means.shape).copy()
    var[[0, -1], d:] = 1e12  # edges: the delta windows run off the utterance
    prec = 1.0 / var
    # Frame t of window k sits at row t + 1 of the padded arrays; rows 0 and T + 1 are zero.
    pp = np.zeros((3, t + 2, d))
    pm = np.zeros((3, t + 2, d))
    for k in range(3):
        pp[k, 1:-1] = prec[:, k * d : (k + 1) * d]
        pm[k, 1:-1] = pp[k, 1:-1] * means[:, k * d : (k + 1) * d]
    diags = [np.zeros((max(t - m, 0), d)) for m in range(3)]
    b = np.zeros((t, d))
    for k, w in enumerate(DELTA_WINDOWS):
        for o in (-1, 0, 1):
            if w[o + 1] == 0:
                continue
            b += w[o + 1] * pm[k, 1 - o : 1 - o + t]  # sum over frames t = s - o of W[t, s] p mu
            for m in range(3):
                if o + m <= 1 and w[o + m + 1] != 0 and m < t:  # A[s, s + m] += p[s - o] w[o] w[o + m]
                    diags[m] += (w[o + 1] * w[o + m + 1]) * pp[k, 1 - o : 1 - o + t - m]
    bands = np.zeros((d, 3, t))
    for m in range(3):
        bands[:, 2 - m, m:] = diags[m].T
    return bands, b


def normal_equations(means: np.ndarray, variances: np.ndarray) -> list[tuple[sparse.csr_matrix, np.ndarray]]:
    """Per static dimension j, the MLPG system (A_j, b_j) as a sparse matrix and a vector."""
    from scipy import sparse

    bands, b = banded_normal_equations(means, variances)
    t = b.shape[0]
    systems = []
    for j in range(b.shape[1]):
        upper = [bands[j, 2 - m, m:] for m in range(1, 3) if m < t]
        diagonals = [bands[j, 2], *upper, *upper]
        offsets = [0, *range(1, len(upper) + 1), *(-k for k in range(1, len(upper) + 1))]
        systems.append((sparse.diags(diagonals, offsets, shape=(t, t), format="csr"), b[:, j].copy()))
    return systems


def _solve_banded(bands: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The statics (T, D) solving each dimension's banded MLPG system (LAPACK's banded Cholesky)."""
    t, d = b.shape
    out = np.empty((t, d))
    if t == 1:  # a 1 x 1 system (the bands of width 3 do not fit it)
        return b / bands[:, 2, :].T
    if t == 2:
        bands = bands[:, 1:, :]  # one super-diagonal
    for j in range(d):
        out[:, j] = solveh_banded(bands[j], b[:, j], check_finite=False)
    return out


def mlpg(means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """means (T, 3D) as [static | delta | delta-delta], variances (3D,) or (T, 3D) -> statics (T, D)."""
    return _solve_banded(*banded_normal_equations(means, variances))


def gv_statistics(statics: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Global-variance statistics of a training set (Toda & Tokuda 2007): per dimension, the mean
    and the variance over utterances of each utterance's variance over its frames."""
    v = np.array([np.asarray(x, np.float64).var(axis=0) for x in statics if len(x) > 1])
    if len(v) < 2:
        raise ValueError("global-variance statistics need at least two utterances of two frames or more")
    return v.mean(0), np.maximum(v.var(0), 1e-12 * np.maximum(v.mean(0) ** 2, 1e-30))


def gv_objective(
    means: np.ndarray, variances: np.ndarray, gv_mean: np.ndarray, gv_var: np.ndarray, gv_weight: float = 1.0
):
    """The objective that mlpg_gv minimises (Toda & Tokuda 2007, as in HTS), times 3T: per dimension,
    -(log N(Wc; mu, Sigma) + 3T gv_weight log N(v(c); gv_mean, gv_var)) up to constants, where v(c)
    is the variance of the static trajectory c over the utterance. Returns (f, scale): f(z) gives the
    value and its exact gradient at the scaled statics z (dimension-major, (D * T,)), c = z * scale;
    the statics are scaled to unit training deviation, so that L-BFGS's tolerances mean the same for
    every speaker's units."""
    from scipy import sparse

    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    systems = normal_equations(means, variances)
    big_a = sparse.block_diag([a for a, _ in systems], format="csr")
    big_b = np.concatenate([b for _, b in systems])
    var = np.broadcast_to(np.asarray(variances, np.float64), means.shape)
    mu_v = np.asarray(gv_mean, np.float64)[:d]
    prec_v = 1.0 / np.asarray(gv_var, np.float64)[:d]
    scale = np.repeat(np.sqrt(var[:, :d].mean(0)), t)
    gv_w = gv_weight * 3 * t  # the model term at weight 1, the GV term at 3T: the same optimum

    def objective(z):
        x = z * scale
        ax = big_a @ x
        model = 0.5 * x @ ax - big_b @ x
        c = x.reshape(d, t)
        centred = c - c.mean(1, keepdims=True)
        v = (centred**2).mean(1)
        diff = v - mu_v
        value = model + gv_w * 0.5 * np.sum(prec_v * diff**2)
        grad = (ax - big_b) + np.repeat(gv_w * prec_v * diff, t) * (2.0 / t) * centred.ravel()
        return value, grad * scale

    return objective, scale


def mlpg_gv(
    means: np.ndarray,
    variances: np.ndarray,
    gv_mean: np.ndarray,
    gv_var: np.ndarray,
    gv_weight: float = 1.0,
    max_iterations: int = 200,
) -> np.ndarray:
    """MLPG considering global variance (Toda & Tokuda 2007, as in HTS): maximises, per dimension,
    w * log N(Wc; mu, Sigma) + gv_weight * log N(v(c); gv_mean, gv_var), where v(c) is the variance of
    the static trajectory c over the utterance and w = 1 / (3T), HTS's weight of the model term (the
    number of windows times the frames). Starts, as HTS does, from the MLPG solution scaled about its
    mean to the GV mean, then runs L-BFGS with the exact gradient (gv_objective) to convergence.
    Utterances shorter than 3 frames get plain MLPG."""
    from scipy.optimize import minimize

    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    c0 = mlpg(means, variances)
    if t < 3:
        return c0
    objective, scale = gv_objective(means, variances, gv_mean, gv_var, gv_weight)
    mu_v = np.asarray(gv_mean, np.float64)[:d]
    mean0 = c0.mean(0)
    ratio = np.sqrt(mu_v / np.maximum(c0.var(0), 1e-30))
    start = (mean0 + ratio * (c0 - mean0)).T.ravel() / scale
    res = minimize(objective, start, jac=True, method="L-BFGS-B", options={"maxiter": max_iterations, "gtol": 1e-8})
    return (res.x * scale).reshape(d, t).T


class StreamingMLPG:
    """Sliding-window MLPG for streaming synthesis: frames are given out ``block`` at a time, each
    block from the network's outputs of its frames, ``ahead`` frames after them and ``past`` frames
    before them, the past frames pinned to the statics already given out (variance ``pin`` times
    theirs: the trajectory stays continuous in value, velocity and acceleration from block to
    block). The unknown future past the window is not left free: ``hold`` frames are appended that
    hold the window's last prediction (its static mean, zero velocity and acceleration, the
    training variances), a prior that the mouth stays where it was last seen to go rather than
    anywhere; without it, the window's free end costs the trajectory its accuracy for several frames
    (tests/test_stream.py). A frame thus needs ``ahead`` + ``block`` - 1 frames of look-ahead at
    most, never the utterance. :meth:`push` takes outputs as they come and returns the frames it can
    give; :meth:`finish` the rest at the utterance's end (no hold there: the utterance ends). The
    offline scoring of a streaming system (stage 9) runs the same object over the whole utterance
    (:meth:`run`), so its figures are the stream's.

    Each block is one small MLPG per dimension (past + block + ahead + hold frames), its normal
    equations built as :func:`banded_normal_equations` builds them and solved for every dimension
    at once; the delta windows that run off its ends are dropped as :func:`mlpg` drops them at the
    utterance's."""

    def __init__(self, variances: np.ndarray, ahead: int, past: int = 2, pin: float = 1e-8, block: int = 1,
                 hold: int = 0):
        if ahead < 0 or past < 0 or block < 1 or hold < 0:
            raise ValueError(f"a streaming MLPG needs ahead, past, hold >= 0 and block >= 1, got {ahead}, {past}, "
                             f"{hold}, {block}")
        self.var = np.asarray(variances, np.float64)
        self.d = len(self.var) // 3
        self.ahead, self.past, self.pin, self.block, self.hold = ahead, past, pin, block, hold
        self.means = np.zeros((0, 3 * self.d))
        self._parts: list[np.ndarray] = []  # the statics given out, block by block
        self.emitted = 0
        self._final = False

    @property
    def out(self) -> np.ndarray:
        """The statics given out so far (emitted, D)."""
        if len(self._parts) > 1:
            self._parts = [np.vstack(self._parts)]
        return self._parts[0] if self._parts else np.zeros((0, self.d))

    def _tail(self, s: int, t: int) -> np.ndarray:
        """The statics given out for frames s .. t - 1 (the last few)."""
        rows, need = [], t - s
        for part in reversed(self._parts):
            rows.insert(0, part[-need:])
            need -= len(rows[0])
            if need <= 0:
                break
        return np.vstack(rows)[-(t - s):] if t > s else np.zeros((0, self.d))

    def _solve(self, t: int, stop: int, end: int) -> np.ndarray:
        """The statics of frames t .. stop - 1, from the window around them (``end``: the frames in)."""
        s, e = max(0, t - self.past), min(end, stop + self.ahead)
        d = self.d
        mu = self.means[s:e].copy()
        var = np.broadcast_to(self.var, mu.shape).copy()
        pinned = t - s
        mu[:pinned, :d] = self._tail(s, t)
        var[:pinned, :d] *= self.pin
        if self.hold and not self._final:
            held = np.zeros((self.hold, 3 * d))
            held[:, :d] = mu[-1, :d]
            mu = np.vstack([mu, held])
            var = np.vstack([var, np.broadcast_to(self.var, held.shape)])
        bands, b = banded_normal_equations(mu, var)
        n = len(mu)
        a = np.zeros((d, n, n))
        idx = np.arange(n)
        a[:, idx, idx] = bands[:, 2]
        for m in (1, 2):
            if m < n:
                a[:, idx[:-m], idx[m:]] = bands[:, 2 - m, m:]
                a[:, idx[m:], idx[:-m]] = bands[:, 2 - m, m:]
        return np.linalg.solve(a, b.T[..., None])[:, pinned : pinned + stop - t, 0].T

    def push(self, means: np.ndarray) -> np.ndarray:
        """Takes the next frames' means (k, 3D); returns the statics (m, D) of every block whose
        look-ahead is now in."""
        self.means = np.vstack([self.means, np.asarray(means, np.float64).reshape(-1, 3 * self.d)])
        self._final = False
        return self._emit(len(self.means) - self.ahead, whole_blocks=True)

    def finish(self) -> np.ndarray:
        """The statics of the frames left, at the utterance's end."""
        self._final = True
        return self._emit(len(self.means), whole_blocks=False)

    def _emit(self, upto: int, whole_blocks: bool) -> np.ndarray:
        new = []
        t = self.emitted
        while t < upto:
            stop = t + self.block
            if stop > upto:
                if whole_blocks:
                    break
                stop = upto
            new.append(self._solve(t, stop, len(self.means)))
            self._parts.append(new[-1])
            self.emitted = t = stop
        return np.vstack(new) if new else np.zeros((0, self.d))

    def run(self, means: np.ndarray) -> np.ndarray:
        """The statics (T, D) of a whole utterance's means, block by block as a stream makes them."""
        self.push(means)
        self.finish()
        return self.out

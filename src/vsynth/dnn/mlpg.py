"""Maximum-likelihood parameter generation (Tokuda et al. 2000) for static + delta + delta-delta
means with diagonal variances: per dimension, solve (W' P W) c = W' P mu (a banded system).
The deltas of the first and last frames get a huge variance (zero precision): their windows reach
past the utterance."""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.linalg import solveh_banded

from vsynth.features.outputs import DELTA_WINDOWS


def _window_matrix(window: np.ndarray, num_frames: int) -> sparse.csr_matrix:
    diags, offsets = [], []
    for k, w in zip((-1, 0, 1), window):
        if w != 0:
            diags.append(np.full(num_frames - abs(k), w))
            offsets.append(k)
    return sparse.diags(diags, offsets, shape=(num_frames, num_frames), format="csr")


def normal_equations(means: np.ndarray, variances: np.ndarray) -> list[tuple[sparse.csr_matrix, np.ndarray]]:
    """Per static dimension j, the MLPG system (A_j, b_j): A_j = sum_k W_k' P_kj W_k and
    b_j = sum_k W_k' P_kj mu_kj over the static, delta and delta-delta windows k."""
    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    var = np.broadcast_to(np.asarray(variances, np.float64), means.shape).copy()
    var[[0, -1], d:] = 1e12  # edges: the delta windows run off the utterance
    windows = [_window_matrix(w, t) for w in DELTA_WINDOWS]
    systems = []
    for j in range(d):
        a = sparse.csr_matrix((t, t))
        b = np.zeros(t)
        for k, w in enumerate(windows):
            p = 1.0 / var[:, k * d + j]
            wp = w.T.multiply(p[None, :]).tocsr()
            a = a + wp @ w
            b += wp @ means[:, k * d + j]
        systems.append((a, b))
    return systems


def _solve(systems: list[tuple[sparse.csr_matrix, np.ndarray]]) -> np.ndarray:
    """The statics (T, D) solving each dimension's banded MLPG system."""
    t = len(systems[0][1])
    out = np.zeros((t, len(systems)))
    for j, (a, b) in enumerate(systems):
        bands = np.zeros((3, t))  # upper form for solveh_banded: bands[2 - k, k:] = diag(a, k)
        for k in range(3):
            bands[2 - k, k:] = a.diagonal(k)
        out[:, j] = solveh_banded(bands, b)
    return out


def mlpg(means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """means (T, 3D) as [static | delta | delta-delta], variances (3D,) or (T, 3D) -> statics (T, D)."""
    return _solve(normal_equations(means, variances))


def gv_statistics(statics: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Global-variance statistics of a training set (Toda & Tokuda 2007): per dimension, the mean
    and the variance over utterances of each utterance's variance over its frames."""
    v = np.array([np.asarray(x, np.float64).var(axis=0) for x in statics if len(x) > 1])
    if len(v) < 2:
        raise ValueError("global-variance statistics need at least two utterances of two frames or more")
    return v.mean(0), np.maximum(v.var(0), 1e-12 * np.maximum(v.mean(0) ** 2, 1e-30))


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
    mean to the GV mean, then runs L-BFGS with the exact gradient to convergence. Utterances shorter
    than 3 frames get plain MLPG."""
    from scipy.optimize import minimize

    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    systems = normal_equations(means, variances)
    c0 = _solve(systems)
    if t < 3:
        return c0
    big_a = sparse.block_diag([a for a, _ in systems], format="csr")
    big_b = np.concatenate([b for _, b in systems])
    var = np.broadcast_to(np.asarray(variances, np.float64), means.shape)
    mu_v = np.asarray(gv_mean, np.float64)[:d]
    prec_v = 1.0 / np.asarray(gv_var, np.float64)[:d]
    # The objective is minimised times 3T (the model term at weight 1, the GV term at 3T), the same
    # optimum, and the statics are scaled to unit training deviation, so that L-BFGS's tolerances mean
    # the same for every speaker's units.
    scale = np.repeat(np.sqrt(var[:, :d].mean(0)), t)
    gv_w = gv_weight * 3 * t

    def objective(z):  # z: the scaled statics, dimension-major (d * t,)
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

    mean0 = c0.mean(0)
    ratio = np.sqrt(mu_v / np.maximum(c0.var(0), 1e-30))
    start = (mean0 + ratio * (c0 - mean0)).T.ravel() / scale
    res = minimize(objective, start, jac=True, method="L-BFGS-B", options={"maxiter": max_iterations, "gtol": 1e-8})
    return (res.x * scale).reshape(d, t).T

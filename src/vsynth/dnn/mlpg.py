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


def mlpg(means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """means (T, 3D) as [static | delta | delta-delta], variances (3D,) or (T, 3D) -> statics (T, D)."""
    means = np.asarray(means, np.float64)
    t, d3 = means.shape
    d = d3 // 3
    var = np.broadcast_to(np.asarray(variances, np.float64), means.shape).copy()
    var[[0, -1], d:] = 1e12  # edges: the delta windows run off the utterance
    windows = [_window_matrix(w, t) for w in DELTA_WINDOWS]
    out = np.zeros((t, d))
    for j in range(d):
        a = sparse.csr_matrix((t, t))
        b = np.zeros(t)
        for k, w in enumerate(windows):
            p = 1.0 / var[:, k * d + j]
            wp = w.T.multiply(p[None, :]).tocsr()
            a = a + wp @ w
            b += wp @ means[:, k * d + j]
        bands = np.zeros((3, t))  # upper form for solveh_banded: bands[2 - k, k:] = diag(a, k)
        for k in range(3):
            bands[2 - k, k:] = a.diagonal(k)
        out[:, j] = solveh_banded(bands, b)
    return out

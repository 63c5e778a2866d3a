"""Output features: the AAM vector with its deltas, and mean/variance normalisation."""

from __future__ import annotations

import numpy as np

# Regression windows of the static, delta and delta-delta features (also used by MLPG).
DELTA_WINDOWS = (np.array([0.0, 1.0, 0.0]), np.array([-0.5, 0.0, 0.5]), np.array([1.0, -2.0, 1.0]))


def with_deltas(x: np.ndarray) -> np.ndarray:
    """(T, D) -> (T, 3D): statics, deltas and delta-deltas; the ends are replicated."""
    x = np.asarray(x, np.float64)
    padded = np.vstack([x[:1], x, x[-1:]])
    parts = [sum(w[k] * padded[k : k + len(x)] for k in range(3)) for w in DELTA_WINDOWS]
    return np.hstack(parts).astype(np.float32)


# A dimension whose training standard deviation is below this is constant in training: it gets a
# standard deviation of 1 instead (a floor of 1e-6 made any test value that differs from the training
# constant a z-score in the millions), and its test values are clipped to the training range.
CONSTANT_STD = 1e-3


def floor_std(std: np.ndarray, constant: float = CONSTANT_STD) -> np.ndarray:
    """Standard deviations for z-normalisation: those of dimensions constant in training become 1."""
    std = np.asarray(std, np.float64)
    return np.where(std < constant, 1.0, std)


class RunningStats:
    """Accumulates per-dimension mean, variance and range (in float64)."""

    def __init__(self):
        self.n = 0
        self.sum = None
        self.sumsq = None
        self.min = None
        self.max = None

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64)
        if self.sum is None:
            self.sum = np.zeros(x.shape[1])
            self.sumsq = np.zeros(x.shape[1])
            self.min = np.full(x.shape[1], np.inf)
            self.max = np.full(x.shape[1], -np.inf)
        self.n += len(x)
        self.sum += x.sum(0)
        self.sumsq += (x**2).sum(0)
        if len(x):
            self.min = np.minimum(self.min, x.min(0))
            self.max = np.maximum(self.max, x.max(0))

    def mean_std(self) -> tuple[np.ndarray, np.ndarray]:
        """The mean and the standard deviation, floored by :func:`floor_std`."""
        mean = self.sum / self.n
        var = np.maximum(self.sumsq / self.n - mean**2, 0.0)
        return mean, floor_std(np.sqrt(var))

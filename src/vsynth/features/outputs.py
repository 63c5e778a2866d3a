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


class RunningStats:
    """Accumulates per-dimension mean and variance (in float64)."""

    def __init__(self):
        self.n = 0
        self.sum = None
        self.sumsq = None

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64)
        if self.sum is None:
            self.sum = np.zeros(x.shape[1])
            self.sumsq = np.zeros(x.shape[1])
        self.n += len(x)
        self.sum += x.sum(0)
        self.sumsq += (x**2).sum(0)

    def mean_std(self, floor: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        mean = self.sum / self.n
        var = np.maximum(self.sumsq / self.n - mean**2, 0.0)
        return mean, np.maximum(np.sqrt(var), floor)

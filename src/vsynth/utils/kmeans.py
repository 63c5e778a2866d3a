"""Seeded k-means, the one clustering of the project (frame selection of stage 2, DVs of stage 4)."""

from __future__ import annotations

import numpy as np


def kmeans(vectors: np.ndarray, k: int, seed: int, restarts: int = 5, iterations: int = 50):
    """(centroids, labels, inertia) of the best of ``restarts`` k-means++ runs by inertia; run ``r``
    is seeded with ``[seed, r]``."""
    from scipy.cluster.vq import kmeans2

    if len(vectors) < k:
        raise ValueError(f"cannot make {k} clusters of {len(vectors)} vectors")
    best = None
    for r in range(restarts):
        centroids, labels = kmeans2(vectors, k, iter=iterations, minit="++", seed=np.random.default_rng([seed, r]))
        inertia = float(((vectors - centroids[labels]) ** 2).sum())
        if best is None or inertia < best[2]:
            best = (centroids, labels, inertia)
    return best

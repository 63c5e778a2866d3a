"""Seeded k-means, the one clustering of the project (frame selection of stage 2, DVs of stage 4)."""

from __future__ import annotations

import numpy as np

_VECTORS = None  # the data of the restarts run in forked worker processes


def kmeans_pp(vectors: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """The k-means++ seeding (Arthur & Vassilvitskii 2007) of scipy's ``kmeans2(minit="++")``, the
    same draws giving the same centroids, with each point's squared distance to its nearest chosen
    centroid kept from one pick to the next: k passes over the data where scipy's makes k^2 / 2
    (on stage 4's 16k gestures and 160 DVs, 35 s a restart became 0.7 s)."""
    from scipy.spatial.distance import cdist

    data = vectors[:, None] if vectors.ndim == 1 else vectors
    init = np.empty((k, data.shape[1]))
    nearest = None
    for i in range(k):
        if i == 0:
            index = int(rng.integers(0, data.shape[0]))
        else:
            d2 = cdist(init[i - 1 : i], data, metric="sqeuclidean")[0]
            nearest = d2 if nearest is None else np.minimum(nearest, d2)
            index = int(np.searchsorted((nearest / nearest.sum()).cumsum(), rng.uniform()))
        init[i] = data[index]
    return init[:, 0] if vectors.ndim == 1 else init


def _restart(k: int, seed: int, r: int, iterations: int):
    from scipy.cluster.vq import kmeans2

    vectors = _VECTORS
    start = kmeans_pp(vectors, k, np.random.default_rng([seed, r]))
    centroids, labels = kmeans2(vectors, start, iter=iterations, minit="matrix")
    return centroids, labels, float(((vectors - centroids[labels]) ** 2).sum())


def kmeans(vectors: np.ndarray, k: int, seed: int, restarts: int = 5, iterations: int = 50, jobs: int = 1):
    """(centroids, labels, inertia) of the best of ``restarts`` k-means++ runs by inertia (the first
    of equals); run ``r`` is seeded with ``[seed, r]``, so ``jobs`` parallel processes give the
    same result as one."""
    global _VECTORS
    if len(vectors) < k:
        raise ValueError(f"cannot make {k} clusters of {len(vectors)} vectors")
    _VECTORS = vectors
    try:
        if jobs > 1 and restarts > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            ctx = multiprocessing.get_context("fork")  # the workers share the vectors, nothing is copied
            with ProcessPoolExecutor(min(jobs, restarts), mp_context=ctx) as pool:
                runs = list(pool.map(_restart, *zip(*[(k, seed, r, iterations) for r in range(restarts)])))
        else:
            runs = [_restart(k, seed, r, iterations) for r in range(restarts)]
    finally:
        _VECTORS = None
    best = None
    for run in runs:
        if best is None or run[2] < best[2]:
            best = run
    return best

"""Seeded k-means, the one clustering of the project (frame selection of stage 2, DVs of stage 4)."""

from __future__ import annotations

import numpy as np

_VECTORS = None  # the data of the restarts run in forked worker processes


def _restart(k: int, seed: int, r: int, iterations: int):
    from scipy.cluster.vq import kmeans2

    vectors = _VECTORS
    centroids, labels = kmeans2(vectors, k, iter=iterations, minit="++", seed=np.random.default_rng([seed, r]))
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

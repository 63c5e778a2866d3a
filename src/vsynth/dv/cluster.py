"""Normalising gestures and clustering them into dynamic visemes.

A gesture (its frames of AAM vectors) is resampled to a fixed number of frames by linear
interpolation and flattened; its log duration (in frames), weighted, is appended. The trajectory keeps
the AAM's own units, each coefficient weighted by its variance, as the AAM distance between two mouth
shapes is: one scale for all of its dimensions (the root mean variance over them), so that coefficient 1,
the widest mouth motion, weighs as much as it moves and the noise-level coefficient 30 as little.
(Each dimension was z-normalised before: coefficient 30 weighed as much as coefficient 1, and classes
split on appearance noise rather than on gesture.) The log duration is z-normalised and times
``duration_weight``, the deviations of as many trajectory dimensions as its square (z-normalising the
weighted value, as before, cancelled the weight). Clustering is seeded k-means (k-means++
initialisation, the best of several restarts by inertia); a gesture's DV is its nearest centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsynth.utils.kmeans import kmeans


def resample(gesture: np.ndarray, length: int) -> np.ndarray:
    g = np.asarray(gesture, float)
    if len(g) == 1:
        return np.repeat(g, length, axis=0)
    src = np.linspace(0, len(g) - 1, length)
    lo = np.floor(src).astype(int)
    hi = np.minimum(lo + 1, len(g) - 1)
    w = (src - lo)[:, None]
    return g[lo] * (1 - w) + g[hi] * w


def gesture_vector(gesture: np.ndarray, length: int, num_params: int, duration_weight: float) -> np.ndarray:
    r = resample(np.asarray(gesture)[:, :num_params], length).ravel()
    return np.concatenate([r, [duration_weight * np.log(len(gesture))]])


@dataclass
class DvModel:
    centroids: np.ndarray  # (N, D) in normalised units
    mean: np.ndarray  # (D,)
    std: np.ndarray  # (D,)
    length: int
    num_params: int
    duration_weight: float

    def vectors(self, gestures: list[np.ndarray]) -> np.ndarray:
        v = np.stack([gesture_vector(g, self.length, self.num_params, self.duration_weight) for g in gestures])
        return (v - self.mean) / self.std

    def assign(self, gestures: list[np.ndarray]) -> np.ndarray:
        v = self.vectors(gestures)
        d = ((v[:, None, :] - self.centroids[None]) ** 2).sum(2)
        return d.argmin(1)

    def centroid_trajectory(self, index: int) -> np.ndarray:
        """(length, num_params) mean AAM trajectory of a DV, and its duration in frames."""
        v = self.centroids[index] * self.std + self.mean
        return v[:-1].reshape(self.length, self.num_params)

    def centroid_frames(self, index: int) -> float:
        v = self.centroids[index] * self.std + self.mean
        return float(np.exp(v[-1] / self.duration_weight)) if self.duration_weight else float("nan")


def learn(
    gestures: list[np.ndarray],
    num_classes: int,
    seed: int,
    length: int,
    num_params: int,
    duration_weight: float,
    restarts: int,
    jobs: int = 1,
) -> tuple[DvModel, np.ndarray]:
    """DVs by k-means of the normalised gesture vectors; the settings are conf/dv.yaml's (no defaults here)."""
    raw = np.stack([gesture_vector(g, length, num_params, duration_weight) for g in gestures])
    mean, std = raw.mean(0), np.empty(raw.shape[1])
    std[:-1] = np.sqrt(raw[:, :-1].var(0).mean()) + 1e-8  # one scale: each coefficient weighs its variance
    log_frames_std = raw[:, -1].std() / duration_weight if duration_weight else 0.0
    std[-1] = log_frames_std if log_frames_std > 1e-8 else 1.0  # z(log frames) * duration_weight
    try:
        centroids, labels, _ = kmeans((raw - mean) / std, num_classes, seed, restarts, jobs=jobs)
    except ValueError:
        raise ValueError(f"cannot make {num_classes} dynamic visemes from {len(gestures)} gestures") from None
    return DvModel(centroids, mean, std, length, num_params, duration_weight), labels

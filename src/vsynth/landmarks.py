"""The 34 facial landmarks of vsynth's AAM: lips 20, jaw 9, nostrils 5.

Index order (conf/landmarks.txt lists it with names): 0-19 are dlib/iBUG points 48-67 (outer lip
48-59 clockwise from the left corner, inner lip 60-67), 20-28 are jaw points 4-12 (from the left
lower cheek through the chin to the right), 29-33 are nostril points 31-35 (left to right).
"""

from __future__ import annotations

import os

import numpy as np

DLIB_INDICES: tuple[int, ...] = tuple(range(48, 68)) + tuple(range(4, 13)) + tuple(range(31, 36))
NUM_POINTS = len(DLIB_INDICES)
LIPS = slice(0, 20)
OUTER_LIP = slice(0, 12)
INNER_LIP = slice(12, 20)
JAW = slice(20, 29)
NOSTRILS = slice(29, 34)
NAMES: tuple[str, ...] = (
    tuple(f"outer_lip_{i}" for i in range(12))
    + tuple(f"inner_lip_{i}" for i in range(8))
    + tuple(f"jaw_{i}" for i in range(9))
    + tuple(f"nostril_{i}" for i in range(5))
)


class PtsError(ValueError):
    """A malformed .pts file; the message names it."""


def write_pts(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write an iBUG .pts file (1-based pixel convention is not applied: coordinates as given)."""
    from vsynth.utils.fileio import atomic_write

    points = np.asarray(points, dtype=float)
    with atomic_write(path) as f:
        f.write(f"version: 1\nn_points: {len(points)}\n{{\n")
        for x, y in points:
            f.write(f"{x:.3f} {y:.3f}\n")
        f.write("}\n")


def read_pts(path: str | os.PathLike) -> np.ndarray:
    """Read an iBUG .pts file into an (N, 2) array."""
    with open(path, encoding="utf-8") as f:
        lines = [line.strip() for line in f if line.strip()]
    try:
        n = int(next(line for line in lines if line.startswith("n_points")).split(":")[1])
        start = lines.index("{") + 1
        end = lines.index("}")
        points = np.array([[float(v) for v in line.split()] for line in lines[start:end]])
    except (StopIteration, ValueError, IndexError) as e:
        raise PtsError(f"{path}: not an iBUG .pts file ({e})") from None
    if points.shape != (n, 2):
        raise PtsError(f"{path}: expected {n} points of 2 coordinates, got {points.shape}")
    return points

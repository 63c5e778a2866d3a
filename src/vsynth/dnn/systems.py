"""Which inputs a DNN system sees: its feature groups, the number of DVs, the dense positions."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsynth.features.frames import (
    ALL_GROUPS,
    ID_COLUMNS,
    NUMERIC_NAMES,
    WINDOW_MS,
    Compact,
    active_indices,
    window_frames,
)


@dataclass(frozen=True)
class FeatureSystem:
    """A feature system: its groups, and the reach of its unit windows (ph_window, dv_window) in
    ms each side of the frame, so that the window means the same time span at any frame rate."""

    groups: list[str]
    window_ms: float = WINDOW_MS

    def window(self, rate: float) -> int:
        """Frames each side of the window at ``rate`` fps (16 at 100 fps for the seed's 160 ms)."""
        return window_frames(self.window_ms, rate)


def read_system(path) -> FeatureSystem:
    """A feature system file: ``groups: [...]``, a non-empty list of known group names, and
    optionally ``window_ms`` (default 160, the seed's K = 33 frames at 100 fps). Errors name the file."""
    from vsynth.utils.config import ConfigError, read_settings

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such feature system")
    values = read_settings(path, ConfigError)
    unknown = sorted(set(values) - {"groups", "window_ms"})
    if unknown:
        raise ConfigError(f"{path}: unknown setting(s) {', '.join(unknown)}")
    window_ms = values.get("window_ms", WINDOW_MS)
    if isinstance(window_ms, bool) or not isinstance(window_ms, (int, float)) or not window_ms >= 0:
        raise ConfigError(f"{path}: setting 'window_ms' must be a number of ms >= 0, got {window_ms!r}")
    groups = values.get("groups")
    if not isinstance(groups, list) or not groups or not all(isinstance(g, str) for g in groups):
        raise ConfigError(f"{path}: setting 'groups' must be a non-empty list of feature group names, got {groups!r}")
    bad = [g for g in groups if g not in ALL_GROUPS]
    if bad:
        raise ConfigError(f"{path}: unknown feature group(s) {', '.join(bad)} (known: {', '.join(ALL_GROUPS)})")
    return FeatureSystem(groups, float(window_ms))


def system_groups(features_dir: str, name: str) -> FeatureSystem:
    """The feature system ``<features_dir>/<name>.yaml``."""
    return read_system(Path(features_dir) / f"{name}.yaml")


def dense_positions(groups: list[str], num_dvs: int, window: int) -> np.ndarray:
    c = Compact(np.zeros((1, len(ID_COLUMNS)), np.int32), np.zeros((1, len(NUMERIC_NAMES)), np.float32))
    return active_indices(c, groups, num_dvs, window)[2]


def num_dvs_of(dv_model: str) -> int:
    if dv_model == "none":
        return 0
    with np.load(dv_model) as z:
        return len(z["centroids"])

"""Which inputs a DNN system sees: its feature groups, the number of DVs, the dense positions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vsynth.features.frames import Compact, active_indices


def read_system(path) -> list[str]:
    """The feature groups of a feature system file (``groups: [...]``), checked: a mapping whose
    only setting is a non-empty list of known group names. Errors name the file."""
    from vsynth.features.frames import ALL_GROUPS
    from vsynth.utils.config import ConfigError, read_settings

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such feature system")
    values = read_settings(path, ConfigError)
    unknown = sorted(set(values) - {"groups"})
    if unknown:
        raise ConfigError(f"{path}: unknown setting(s) {', '.join(unknown)}")
    groups = values.get("groups")
    if not isinstance(groups, list) or not groups or not all(isinstance(g, str) for g in groups):
        raise ConfigError(f"{path}: setting 'groups' must be a non-empty list of feature group names, got {groups!r}")
    bad = [g for g in groups if g not in ALL_GROUPS]
    if bad:
        raise ConfigError(f"{path}: unknown feature group(s) {', '.join(bad)} (known: {', '.join(ALL_GROUPS)})")
    return groups


def system_groups(features_dir: str, name: str) -> list[str]:
    return read_system(Path(features_dir) / f"{name}.yaml")


def dense_positions(groups: list[str], num_dvs: int) -> np.ndarray:
    from vsynth.features.frames import ID_COLUMNS, NUMERIC_NAMES

    c = Compact(np.zeros((1, len(ID_COLUMNS)), np.int32), np.zeros((1, len(NUMERIC_NAMES)), np.float32))
    return active_indices(c, groups, num_dvs)[2]


def num_dvs_of(dv_model: str) -> int:
    if dv_model == "none":
        return 0
    with np.load(dv_model) as z:
        return len(z["centroids"])

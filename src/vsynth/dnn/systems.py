"""Which inputs a DNN system sees: its feature groups, the number of DVs, the dense positions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from vsynth.features.frames import Compact, active_indices


def system_groups(features_dir: str, name: str) -> list[str]:
    path = Path(features_dir) / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such feature system")
    return yaml.safe_load(path.read_text())["groups"]


def dense_positions(groups: list[str], num_dvs: int) -> np.ndarray:
    from vsynth.features.frames import ID_COLUMNS, NUMERIC_NAMES

    c = Compact(np.zeros((1, len(ID_COLUMNS)), np.int32), np.zeros((1, len(NUMERIC_NAMES)), np.float32))
    return active_indices(c, groups, num_dvs)[2]


def num_dvs_of(dv_model: str) -> int:
    if dv_model == "none":
        return 0
    with np.load(dv_model) as z:
        return len(z["centroids"])

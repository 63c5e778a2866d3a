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
    ms each side of the frame, so that the window means the same time span at any frame rate.

    A streaming system (``lookahead_ms`` set) makes each frame from the input up to that far ahead
    of it, and is trained on inputs bounded so (:func:`vsynth.features.frames.bound_lookahead`):
    of its look-ahead, the sliding-window MLPG (:class:`vsynth.mlpg.StreamingMLPG`) takes
    ``mlpg_lookahead_ms`` of the network's outputs ahead of each block of ``mlpg_block_ms`` it gives
    out (a block's first frame waits for the block's last: ahead + block - 1 frames), with
    ``mlpg_hold_ms`` of the last prediction held past its window; the rest goes to the inputs
    (which must then be known that much further on)."""

    groups: list[str]
    window_ms: float = WINDOW_MS
    lookahead_ms: float | None = None
    mlpg_lookahead_ms: float = 40.0
    mlpg_block_ms: float = 40.0
    mlpg_hold_ms: float = 200.0

    def window(self, rate: float) -> int:
        """Frames each side of the window at ``rate`` fps (16 at 100 fps for the seed's 160 ms)."""
        return window_frames(self.window_ms, rate)

    @property
    def streaming(self) -> bool:
        return self.lookahead_ms is not None

    def mlpg(self, rate: float) -> dict:
        """The streaming MLPG's settings in frames: ahead, block, hold (:class:`vsynth.mlpg.StreamingMLPG`)."""
        return {"ahead": window_frames(self.mlpg_lookahead_ms, rate),
                "block": max(1, window_frames(self.mlpg_block_ms, rate)),
                "hold": window_frames(self.mlpg_hold_ms, rate)}

    def mlpg_ahead(self, rate: float) -> int:
        """Frames the streaming MLPG makes a frame wait for at most: its look-ahead and its block's."""
        m = self.mlpg(rate)
        return m["ahead"] + m["block"] - 1

    def input_ahead(self, rate: float) -> int | None:
        """Frames ahead of a frame whose arrival units its inputs may read (None: offline, all)."""
        if not self.streaming:
            return None
        return window_frames(self.lookahead_ms, rate) - self.mlpg_ahead(rate)


def read_system(path) -> FeatureSystem:
    """A feature system file: ``groups: [...]``, a non-empty list of known group names, and
    optionally ``window_ms`` (default 160, the seed's K = 33 frames at 100 fps). Errors name the file."""
    from vsynth.utils.config import ConfigError, read_settings

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such feature system")
    values = read_settings(path, ConfigError)
    streaming_keys = ("mlpg_lookahead_ms", "mlpg_block_ms", "mlpg_hold_ms")
    unknown = sorted(set(values) - {"groups", "window_ms", "lookahead_ms", *streaming_keys})
    if unknown:
        raise ConfigError(f"{path}: unknown setting(s) {', '.join(unknown)}")
    ms = {}
    for key, default in (("window_ms", WINDOW_MS), ("lookahead_ms", None), ("mlpg_lookahead_ms", 40.0),
                         ("mlpg_block_ms", 40.0), ("mlpg_hold_ms", 200.0)):
        v = values.get(key, default)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0):
            raise ConfigError(f"{path}: setting '{key}' must be a number of ms >= 0, got {v!r}")
        ms[key] = None if v is None else float(v)
    groups = values.get("groups")
    if not isinstance(groups, list) or not groups or not all(isinstance(g, str) for g in groups):
        raise ConfigError(f"{path}: setting 'groups' must be a non-empty list of feature group names, got {groups!r}")
    bad = [g for g in groups if g not in ALL_GROUPS]
    if bad:
        raise ConfigError(f"{path}: unknown feature group(s) {', '.join(bad)} (known: {', '.join(ALL_GROUPS)})")
    if ms["lookahead_ms"] is not None:
        from vsynth.features.frames import DV_GROUPS

        dv = [g for g in groups if g in DV_GROUPS]
        if dv:  # the DV predictor decodes whole utterances
            raise ConfigError(f"{path}: a streaming system (lookahead_ms) cannot read the DV tier ({', '.join(dv)})")
    elif set(streaming_keys) & set(values):
        raise ConfigError(f"{path}: settings {', '.join(k for k in streaming_keys if k in values)} go with "
                          "'lookahead_ms' (a streaming system)")
    fs = FeatureSystem(groups, ms["window_ms"], ms["lookahead_ms"], ms["mlpg_lookahead_ms"], ms["mlpg_block_ms"],
                       ms["mlpg_hold_ms"])
    if fs.streaming and fs.input_ahead(100.0) < 0:
        raise ConfigError(f"{path}: the MLPG's look-ahead and block ({fs.mlpg_lookahead_ms:g} + "
                          f"{fs.mlpg_block_ms:g} ms) leave the inputs less than nothing of lookahead_ms "
                          f"{fs.lookahead_ms:g}")
    return fs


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

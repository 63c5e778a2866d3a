"""Settings of the AAM stages (conf/aam.yaml)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass


class AamConfigError(ValueError):
    pass


@dataclass
class AamConfig:
    num_frames: int = 60
    frame_step: int = 5
    max_videos: int = 200
    seed: int = 0
    colour: bool = True
    shape_variance: float = 0.98
    texture_variance: float = 0.98
    dim: int = 30
    margin: float = 0.06
    max_iterations: int = 20
    tolerance: float = 0.02
    reinit_factor: float = 2.0
    reinit_floor: float = 4.0
    frame_rate: float = 100.0

    def validate(self) -> None:
        if self.num_frames < 3:
            raise AamConfigError(f"num_frames must be at least 3, got {self.num_frames}")
        if self.dim < 1:
            raise AamConfigError(f"dim must be positive, got {self.dim}")
        for name in ("shape_variance", "texture_variance"):
            if not 0 < getattr(self, name) <= 1:
                raise AamConfigError(f"{name} must be in (0, 1]")
        if self.frame_rate <= 0 or self.frame_step < 1 or self.max_iterations < 1:
            raise AamConfigError("frame_rate, frame_step and max_iterations must be positive")

    def to_dict(self) -> dict:
        return asdict(self)


def load_aam_config(path: str | os.PathLike | None) -> AamConfig:
    from vsynth.utils.config import load_dataclass

    config = load_dataclass(AamConfig, path, AamConfigError)
    config.validate()
    return config

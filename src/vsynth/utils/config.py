"""Dataclass settings read from YAML: unknown keys are errors that name the file."""

from __future__ import annotations

import os
from dataclasses import fields
from typing import TypeVar

import yaml

T = TypeVar("T")


def load_dataclass(cls: type[T], path: str | os.PathLike | None, error: type[Exception] = ValueError, **overrides) -> T:
    """``cls(**yaml values, **overrides)``; overrides that are None are ignored."""
    values = {}
    if path:
        with open(path, encoding="utf-8") as f:
            values = yaml.safe_load(f) or {}
        if not isinstance(values, dict):
            raise error(f"{path}: expected a mapping of settings")
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise error(f"{path}: unknown setting(s) {', '.join(unknown)}")
    values.update({k: v for k, v in overrides.items() if v is not None})
    return cls(**values)

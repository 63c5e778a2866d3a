"""Dataclass settings read from YAML.

A settings file is a mapping of keys to values. ``base: <file>`` (a path relative to the file)
takes every setting of another file first, so that variants state only what they change. Unknown
keys are errors that name the file; so are settings that the dataclass has no default for and that
no file gives (the stage configs under conf/ are the one place their defaults are stated).
"""

from __future__ import annotations

import os
from dataclasses import MISSING, fields
from pathlib import Path
from typing import TypeVar

import yaml

T = TypeVar("T")


def _chain(path: str | os.PathLike, error: type[Exception] = ValueError) -> list[tuple[Path, dict]]:
    """The file and its ``base`` chain, the file first, each with its own settings (``base`` removed)."""
    chain: list[tuple[Path, dict]] = []
    path = Path(path)
    while True:
        if any(path.resolve() == p.resolve() for p, _ in chain):
            raise error(f"{chain[-1][0]}: 'base' chain loops back to {path}")
        with open(path, encoding="utf-8") as f:
            values = yaml.safe_load(f) or {}
        if not isinstance(values, dict):
            raise error(f"{path}: expected a mapping of settings")
        base = values.pop("base", None)
        chain.append((path, values))
        if base is None:
            return chain
        base_path = path.parent / str(base)
        if not base_path.is_file():
            raise error(f"{path}: base '{base}' is not a file ({base_path})")
        path = base_path


def read_settings(path: str | os.PathLike, error: type[Exception] = ValueError) -> dict:
    """The settings of a file, its ``base`` chain merged in (the file's own settings win)."""
    merged: dict = {}
    for _, values in reversed(_chain(path, error)):
        merged.update(values)
    return merged


def settings_files(path: str | os.PathLike) -> list[Path]:
    """The file and its ``base`` chain, the file first."""
    return [p for p, _ in _chain(path)]


def load_dataclass(cls: type[T], path: str | os.PathLike | None, error: type[Exception] = ValueError, **overrides) -> T:
    """``cls(**settings of path, **overrides)``; overrides that are None are ignored."""
    values = read_settings(path, error) if path else {}
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise error(f"{path}: unknown setting(s) {', '.join(unknown)}")
    values.update({k: v for k, v in overrides.items() if v is not None})
    required = [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING]
    missing = [k for k in required if k not in values]
    if missing:
        raise error(f"{path or cls.__name__}: missing setting(s) {', '.join(missing)}")
    for f in fields(cls):  # YAML writes 100 for 100.0: a float setting takes an integer as the float
        if f.type in (float, "float") and isinstance(values.get(f.name), int) and not isinstance(values[f.name], bool):
            values[f.name] = float(values[f.name])
    return cls(**values)

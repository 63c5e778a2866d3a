"""Dataclass settings read from YAML.

A settings file is a mapping of keys to values. ``base: <file>`` (a path relative to the file)
takes every setting of another file first, so that variants state only what they change. Unknown
keys are errors that name the file; so are settings that the dataclass has no default for and that
no file gives (the stage configs under conf/ are the one place their defaults are stated).

Every value is checked at load time against the field's type and, where the class states one in
its ``RANGES`` (``{"name": "(0, inf)"}``, intervals in the usual notation), its range; the one
error names the file, the key, what was expected and the value found. YAML's scientific notation
without a decimal point (``5e-2``, a string to YAML 1.1) reads as the number it means.
"""

from __future__ import annotations

import math
import os
import re
import typing
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A settings file that cannot be used; the message names the file and the key."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-3``/``5E+2`` as floats (YAML 1.2's rule) and refuses a key
    given twice in one mapping (YAML's spec forbids it; PyYAML would silently keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                lines = f"lines {seen[key] + 1} and {key_node.start_mark.line + 1}"
                raise yaml.constructor.ConstructorError(
                    None, None, f"setting '{key}' given twice ({lines})", key_node.start_mark
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def yaml_load(text_or_stream) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats: what every settings file is read with."""
    return yaml.load(text_or_stream, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)


def _chain(path: str | os.PathLike, error: type[Exception] = ValueError) -> list[tuple[Path, dict]]:
    """The file and its ``base`` chain, the file first, each with its own settings (``base`` removed)."""
    chain: list[tuple[Path, dict]] = []
    path = Path(path)
    while True:
        if any(path.resolve() == p.resolve() for p, _ in chain):
            raise error(f"{chain[-1][0]}: 'base' chain loops back to {path}")
        try:
            with open(path, encoding="utf-8") as f:
                values = yaml_load(f) or {}
        except FileNotFoundError:
            raise error(f"{path}: no such settings file") from None
        except UnicodeDecodeError as e:
            raise error(f"{path}: not UTF-8 text (byte {e.start})") from None
        except yaml.YAMLError as e:
            where = getattr(e, "problem_mark", None)
            line = f" line {where.line + 1}" if where is not None else ""
            raise error(f"{path}:{line} not valid YAML ({getattr(e, 'problem', None) or e})") from None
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


def _type_name(tp) -> str:
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _conforms(value, tp) -> bool:
    """Whether a YAML value fits a field's annotated type (after int-to-float widening)."""
    if tp is Any:
        return True
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return any(_conforms(value, a) for a in args)
    if tp is type(None):
        return value is None
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, float)
    if tp is str:
        return isinstance(value, str)
    if origin is list or tp is list:
        return isinstance(value, list) and (not args or all(_conforms(v, args[0]) for v in value))
    if origin is tuple:
        return isinstance(value, (list, tuple))
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            return False
        if len(args) == 2:
            return all(_conforms(k, args[0]) and _conforms(v, args[1]) for k, v in value.items())
        return True
    return True  # other annotations are the class's own to check


def _widen(value, tp):
    """YAML writes 100 for 100.0: a float setting (or a list of them) takes integers as floats."""
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if typing.get_origin(tp) is list and typing.get_args(tp) == (float,) and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    if typing.get_origin(tp) in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        if float in typing.get_args(tp) and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
    return value


_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,]+?)\s*,\s*([^,]+?)\s*([\])])\s*$")


def in_range(value, spec: str) -> bool:
    """Whether a number (or every number of a list) lies in an interval such as ``"(0, 1]"``."""
    if isinstance(value, list):
        return all(in_range(v, spec) for v in value)
    m = _INTERVAL.match(spec)
    if not m:
        raise ValueError(f"bad range {spec!r}")
    lo, hi = float(m.group(2)), float(m.group(3))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        return False
    above = value > lo or (m.group(1) == "[" and value == lo)
    below = value < hi or (m.group(4) == "]" and value == hi)
    return above and below


def load_dataclass(
    cls: type[T], path: str | os.PathLike | None, error: type[Exception] = ConfigError, values: dict | None = None,
    **overrides,
) -> T:
    """``cls(**settings of path, **overrides)``; overrides that are None are ignored. Types and the
    class's ``RANGES`` are checked, the first offence raising ``error`` naming file and key.
    ``values``: the settings already read from ``path`` (a part of a file that holds several
    classes' settings), checked as the file's."""
    values = dict(values) if values is not None else read_settings(path, error) if path else {}
    where = path or cls.__name__
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise error(f"{where}: unknown setting(s) {', '.join(unknown)}")
    values.update({k: v for k, v in overrides.items() if v is not None})
    required = [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING]
    missing = [k for k in required if k not in values]
    if missing:
        raise error(f"{where}: missing setting(s) {', '.join(missing)}")
    hints = typing.get_type_hints(cls)
    ranges = getattr(cls, "RANGES", {})
    for name in list(values):
        tp = hints.get(name, Any)
        values[name] = _widen(values[name], tp)
        value = values[name]
        if not _conforms(value, tp):
            got = f"{value!r} ({type(value).__name__})"
            raise error(f"{where}: setting '{name}' must be of type {_type_name(tp)}, got {got}")
        if name in ranges and not in_range(value, ranges[name]):
            raise error(f"{where}: setting '{name}' must lie in {ranges[name]}, got {value!r}")
    try:
        return cls(**values)
    except ValueError as e:  # the class's own checks (__post_init__): the file named, as for the above
        if path and str(path) not in str(e):
            raise type(e)(f"{where}: {e}") from None
        raise

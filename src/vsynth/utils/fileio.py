"""Atomic writes and Kaldi-style text tables (``<key> <value>`` per line)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Iterable, Iterator

# The process umask, read once (os.umask can only be read by setting it).
_UMASK = os.umask(0)
os.umask(_UMASK)


def _mkstemp_public(**kwargs) -> str:
    """mkstemp with the permissions an ordinary open() would give (mkstemp makes 0600 files)."""
    fd, tmp = tempfile.mkstemp(**kwargs)
    os.fchmod(fd, 0o666 & ~_UMASK)
    os.close(fd)
    return tmp


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator:
    """Open a temporary file beside ``path`` and rename it into place only on success.

    A crash or exception leaves ``path`` as it was (absent or the previous version).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _mkstemp_public(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if "b" not in mode:
            kwargs.setdefault("encoding", "utf-8")
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _name_the_file(e, path)
        raise


def _name_the_file(e: BaseException, path: Path) -> None:
    """A write error without a file name (ENOSPC from write(), EFBIG) gets the target's name."""
    if isinstance(e, OSError) and not e.filename and e.errno is not None:
        raise OSError(e.errno, f"{e.strerror or e} writing", str(path)) from e


def atomic_path(path: str | os.PathLike) -> "contextlib.AbstractContextManager[Path]":
    """Yield a temporary path beside ``path`` for writers that need a file name; rename on success."""
    return _atomic_path(Path(path))


@contextlib.contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _mkstemp_public(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _name_the_file(e, path)
        raise


class TableError(ValueError):
    """A malformed line in a Kaldi-style table; the message names the file and line."""


def read_table(path: str | os.PathLike, allow_empty_value: bool = False) -> list[tuple[str, str]]:
    """Read ``<key> <value>`` lines in file order (duplicates and order are the caller's to check)."""
    rows: list[tuple[str, str]] = []
    with open(path, "rb") as f:
        for lineno, raw in enumerate(f, 1):
            try:
                line = raw.decode("utf-8").rstrip("\n")
            except UnicodeDecodeError as e:
                bad = raw[e.start : e.start + 1]
                raise TableError(f"{path}:{lineno}: not UTF-8 text (byte {e.start} of the line is {bad!r})") from None
            if not line.strip():
                raise TableError(f"{path}:{lineno}: empty line")
            parts = line.split(maxsplit=1)
            key = parts[0]
            value = parts[1].strip() if len(parts) > 1 else ""
            if not value and not allow_empty_value:
                raise TableError(f"{path}:{lineno}: key '{key}' has no value")
            rows.append((key, value))
    return rows


def read_dict(path: str | os.PathLike, allow_empty_value: bool = False) -> dict[str, str]:
    """Read a table into a dict, rejecting duplicate keys (the error names file and key)."""
    out: dict[str, str] = {}
    for key, value in read_table(path, allow_empty_value):
        if key in out:
            raise TableError(f"{path}: duplicate key '{key}'")
        out[key] = value
    return out


def save_torch(obj, path: str | os.PathLike) -> None:
    """``torch.save`` atomically and byte-reproducibly: saved through a buffer, the archive's inner
    folder is always "archive", not the (random) temporary file's name."""

    import torch

    buf = io.BytesIO()
    torch.save(_interned(obj), buf)
    with atomic_write(path, "wb") as f:
        f.write(buf.getbuffer())


def _interned(obj):
    """``obj`` with every string interned: pickle then shares equal strings the same way whether
    they were built in this process or read back from a checkpoint (a resumed run's files are then
    byte-identical to an uninterrupted run's)."""

    if isinstance(obj, str):
        return sys.intern(obj)
    if isinstance(obj, dict):
        return {_interned(k): _interned(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_interned(v) for v in obj]
    if isinstance(obj, tuple) and type(obj) is tuple:
        return tuple(_interned(v) for v in obj)
    return obj


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` atomically (a failed write, e.g. a full disk, leaves the old file)."""
    with atomic_write(path) as f:
        f.write(text)


def write_text_if_changed(path: str | os.PathLike, text: str) -> bool:
    """Atomically write ``text`` unless the file already holds exactly it (its mtime then stays,
    so that completion markers of later stages stay valid). Returns whether it wrote."""
    path = Path(path)
    if path.is_file() and path.stat().st_size == len(text.encode("utf-8")) and path.read_text(encoding="utf-8") == text:
        return False
    with atomic_write(path) as f:
        f.write(text)
    return True


def write_table(path: str | os.PathLike, rows: Iterable[tuple[str, str]], sort: bool = True) -> None:
    """Write ``<key> <value>`` lines atomically, sorted in C (byte) order by default; a file that
    already holds the same lines is left untouched."""
    rows = list(rows)
    if sort:
        rows.sort(key=lambda kv: kv[0].encode("utf-8"))
    write_text_if_changed(path, "".join(f"{key} {value}\n" if value != "" else f"{key}\n" for key, value in rows))


def c_sorted(keys: Iterable[str]) -> list[str]:
    """Sort strings in C (byte) order, the order LC_ALL=C sort gives."""
    return sorted(keys, key=lambda k: k.encode("utf-8"))


def write_json(obj, path: str | os.PathLike) -> None:
    """``obj`` as indented JSON, written atomically."""

    with atomic_write(path) as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


def sha256_file(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, read 1 MB at a time (hex)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()

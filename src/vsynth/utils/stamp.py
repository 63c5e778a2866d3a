"""Completion markers that remember what a stage's outputs were made from.

A stage's ``.done`` holds, as JSON, a signature of each of its inputs and options, and of each of
its outputs. The stage is up to date when the marker exists, every input still has the recorded
signature and every output still exists; otherwise it is redone and the reason is said.

An input's signature is what the output depends on, not when the file was touched:

- a settings file (``.yaml``): its parsed settings, so comments and layout do not count;
- an utterance-indexed table (``text``, ``utt2*``, ``*.scp``, ``*.ctm``): a hash of each
  utterance's lines and, in an scp, of the size and modification time of the file the utterance
  points at (replacing a video or an archive in place redoes the stage). The table still holds
  when it only lost utterances: later stages drop the utterances they cannot use from the data
  dir (fix_data_dir), and what remains is still what the stage read;
- another file up to 1 MiB (small models, other markers): its content hash;
- a larger file: its size and modification time;
- a directory: the size and modification time of every file under it (logs, locks, backups and
  temporary files aside), settings files by their parsed settings.

Before a marker is written the outputs are verified: each exists and is not empty, and every
archive an output scp points at exists and is long enough for the offset the scp gives.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

VERSION = 1
SMALL = 1 << 20
SKIP_NAMES = {".lock", ".backup", "log", "__pycache__"}


class StampError(ValueError):
    """An output that fails verification; names the file."""


def _hash_bytes(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def _stat(path: str) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return f"{st.st_size}:{st.st_mtime_ns}"


def scp_targets(path: Path) -> list[tuple[str, int | None]]:
    """The files an scp points at, with the byte offset of each entry (None for whole files)."""
    return [(target, offset) for _, target, offset in scp_entries(path)]


KEYED_NAMES = {"text", "utt2spk", "utt2num_frames", "utt2dur"}


def is_keyed(path: Path) -> bool:
    """An utterance-indexed table (``text``, ``utt2*``, ``*.scp``, ``*.ctm``)."""
    return path.name in KEYED_NAMES or path.suffix in (".scp", ".ctm")


def keyed_signature(path: Path) -> dict:
    """``{"utts": {utt: hash of its lines (and, in an scp, of the size and time of its file)}}``."""
    lines: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        for raw in f:
            key = raw.split(maxsplit=1)[0].decode("utf-8", "replace") if raw.strip() else ""
            lines.setdefault(key, []).append(raw)
    targets = {utt: target for utt, target, _ in scp_entries(path)} if path.suffix == ".scp" else {}
    out = {}
    for utt, rows in lines.items():
        h = hashlib.sha256(b"".join(rows))
        if utt in targets:
            h.update(_stat(targets[utt]).encode())
        out[utt] = h.hexdigest()[:16]
    return {"utts": out}


def scp_entries(path: Path) -> list[tuple[str, str, int | None]]:
    """(utterance, file, byte offset or None) of each line of an scp."""
    out = []
    with open(path, "rb") as f:
        for raw in f:
            parts = raw.decode("utf-8", "replace").rstrip("\n").split(maxsplit=1)
            if len(parts) < 2:
                continue
            value = parts[1].strip()
            head, sep, tail = value.rpartition(":")
            if sep and tail.isdigit() and not os.path.exists(value):
                out.append((parts[0], head, int(tail)))
            else:
                out.append((parts[0], value, None))
    return out


def same(recorded, now) -> bool:
    """Whether an input still holds: equal, or an utterance-indexed table that only lost utterances
    (a later stage's fix_data_dir drops what it could not use; what remains is still what was read)."""
    if isinstance(recorded, dict) and isinstance(now, dict) and set(recorded) == set(now) == {"utts"}:
        rec, cur = recorded["utts"], now["utts"]
        return bool(cur) and all(rec.get(u) == h for u, h in cur.items())
    return recorded == now


def file_signature(path: Path) -> str | dict:
    if is_keyed(path):
        return keyed_signature(path)
    if path.suffix in (".yaml", ".yml"):
        from vsynth.utils.config import yaml_load

        try:
            parsed = yaml_load(path.read_text(encoding="utf-8"))
            return "settings:" + hashlib.sha256(json.dumps(parsed, sort_keys=True, default=str).encode()).hexdigest()
        except Exception:  # noqa: BLE001 - an unreadable config: its bytes (its loader will say what is wrong)
            pass
    st = path.stat()
    return _hash_bytes(path) if st.st_size <= SMALL else f"{st.st_size}:{st.st_mtime_ns}"


def _skipped(name: str) -> bool:
    return name in SKIP_NAMES or (name.startswith(".") and ".tmp" in name)


def signature(path: str | os.PathLike) -> object:
    p = Path(path)
    if p.is_dir():
        out = {}
        for root, dirs, files in os.walk(p):
            dirs[:] = sorted(d for d in dirs if not _skipped(d))
            for name in sorted(files):
                if not _skipped(name):
                    f = Path(root) / name
                    out[str(f.relative_to(p))] = file_signature(f) if f.suffix in (".yaml", ".yml") else _stat(str(f))
        return out
    if p.is_file():
        return file_signature(p)
    return None


def _load(marker: Path) -> dict | None:
    try:
        stamp = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return stamp if isinstance(stamp, dict) and stamp.get("version") == VERSION else None


def check(marker: str | os.PathLike, inputs: list[str], options: str = "") -> str | None:
    """None when the stage is up to date, else the reason it is not."""
    marker = Path(marker)
    if not marker.is_file():
        return "not done yet"
    stamp = _load(marker)
    if stamp is None:
        return f"{marker} was written by an older vsynth or is damaged"
    if stamp.get("options", "") != options:
        return f"its options changed ({stamp.get('options', '')!r} -> {options!r})"
    recorded = stamp.get("inputs", {})
    inputs = list(dict.fromkeys(inputs))  # an input named twice is one input
    if sorted(recorded) != sorted(inputs):
        return "its list of inputs changed"
    for path in inputs:
        now = signature(path)
        if now is None:
            return f"input {path} is missing"
        if not same(recorded[path], now):
            return f"input {path} changed"
    for path in stamp.get("outputs", {}):
        if not os.path.exists(path):
            return f"output {path} is missing"
        if path.endswith(".scp"):
            for target, _ in scp_targets(Path(path)):
                if not os.path.exists(target):
                    return f"{target}, named in output {path}, is missing"
    return None


def verify_output(path: str) -> None:
    """Raise StampError unless ``path`` exists, is not empty and (an scp) points at complete files."""
    p = Path(path)
    if p.is_dir():
        return
    if not p.is_file():
        raise StampError(f"output {path} was not written")
    if p.stat().st_size == 0:
        raise StampError(f"output {path} is empty")
    if p.suffix == ".scp":
        sizes: dict[str, int] = {}
        for target, offset in scp_targets(p):
            if target not in sizes:
                if not os.path.isfile(target):
                    raise StampError(f"{target}, named in output {path}, does not exist")
                sizes[target] = os.path.getsize(target)
            if offset is not None and offset >= sizes[target]:
                raise StampError(
                    f"{target}, named in output {path}, is shorter ({sizes[target]} bytes) than offset {offset}"
                )


def write(marker: str | os.PathLike, inputs: list[str], outputs: list[str], options: str = "") -> None:
    """Verify the outputs, then write the marker atomically."""
    from vsynth.utils.fileio import write_text

    for path in outputs:
        verify_output(path)
    missing = [p for p in inputs if not os.path.exists(p)]
    if missing:
        raise StampError(f"input {missing[0]} disappeared while the stage ran")
    stamp = {
        "version": VERSION,
        "options": options,
        "inputs": {p: signature(p) for p in inputs},
        "outputs": {p: signature(p) if not Path(p).is_dir() else "dir" for p in outputs},
    }
    write_text(marker, json.dumps(stamp, indent=1, sort_keys=True) + "\n")

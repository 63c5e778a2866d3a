"""Completion markers that remember what a stage's outputs were made from, and by which run of the
stages before it (a chain of stamps).

A stage's ``.done`` holds, as JSON, a signature of each of its inputs, its options and each of its
outputs, the stage number and command that wrote it, a run id (a digest of what the run made: a
stage redone to the very same bytes keeps it), and for each input that another stage wrote, that
stage's marker and run id (its producer). A stage that starts its work leaves ``<marker>.info``
(stage, command, inputs) and removes its marker, so that until it finishes, every file under its
directory and every output it declared reads as "not finished".

``check`` answers one of three things about a stage about to run (``VSYNTH_CHECK_CHAIN=false``
checks only the stage's own marker, as before the chain: for trying one step on inputs made by
hand; a later run with the chain redoes what that step wrote):

- **up to date** (0): its marker exists, every input and output still has the recorded signature,
  and every producer is the very run it read;
- **redo** (1): something it reads changed, or a producer was redone since, or an output was
  damaged; the reason is said;
- **refuse** (3): a producer is not finished and current: its marker is missing (never finished,
  or killed mid-run: a stage removes its marker before it redoes anything), its outputs were
  changed or damaged since it wrote them, its own inputs changed since it ran (a settings file
  edited and the stage not rerun), or one of *its* producers is in such a state, and so on up the
  chain. The one line names the earliest such stage and the command that reruns it
  (``./run.sh --stage N`` goes on through every later stage).

Signatures are what an output depends on, never when a file was touched:

- a settings file (``.yaml``): its parsed settings, so comments and layout do not count;
- an utterance-indexed table (``text``, ``utt2*``, ``*.scp``, ``*.ctm``): a hash of each
  utterance's lines and, in an scp, of the content of the file the utterance points at;
- any other file: its content (SHA-256). Digests of large files are kept in a cache keyed by the
  file's inode, size and modification time (``exp/.digests/``), so a check reads a file again
  only after it changed, and a copied or restored corpus with new times is not a change;
- a directory: the signature of every file under it (logs, locks, backups, temporary files aside).

**Utterance sets.** Removing utterances from an input table counts as a change for every stage
whose output depends on the set (models, statistics, DVs, networks, scores: the default). A stage
with per-utterance outputs (marked ``per_utterance``) drops them instead: the lost utterances'
lines are removed from its output tables, nothing is redone, and it says so. Utterances that the
recipe itself dropped from a data dir (``fix_data_dir --recorded-by``, listed in the data dir's
``.dropped``) are not a change: an undisturbed run drops them at the same place.

Before a marker is written the outputs are verified: each exists and is not empty, and every
record an output scp points at lies wholly inside its archive (a Kaldi matrix or vector header is
read and its size checked against the file), so an archive cut short is named, not marked done.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import struct
from pathlib import Path

VERSION = 2
REGISTRY = ".producers"
DROPPED = ".dropped"
SKIP_NAMES = {".lock", ".backup", "log", "__pycache__", REGISTRY, REGISTRY + ".lock", DROPPED}

UP_TO_DATE, REDO, REFUSE = 0, 1, 3


class StampError(ValueError):
    """An output that fails verification; names the file."""


# --------------------------------------------------------------------------------------- digests


def _stat_key(path: str) -> list | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_ino, st.st_size, st.st_mtime_ns]


class _DigestCache:
    """What is kept across processes, under ``$VSYNTH_DIGESTS`` or ``exp/.digests/`` where the
    working directory has an ``exp``: the SHA-256 of each file read, and the signature of each
    file signed, each valid while the files it was made from keep their inode, size and
    modification time (as git's index trusts a file's stat). A no-op rerun then reads no file's
    content twice.

    One small JSON file per entry (``d/`` digests, ``s/`` signatures, named by the SHA-1 of the
    entry's path), read only when a check asks for that entry and written atomically: a check reads
    the few entries of what it checks, not the whole cache (a GRID build has 7,500 entries, 2.8 MB
    that each of the recipe's ~200 checks of a rerun read whole when they were one file), and
    concurrent steps need no lock (two writers of one entry write the same facts)."""

    def __init__(self):
        self.root: Path | None = None
        self._resolved = False
        self.digests: dict[str, list | None] = {}
        self.signatures: dict[str, dict | None] = {}
        self.new: dict[tuple[str, str], object] = {}

    def _dir(self) -> Path | None:
        if not self._resolved:
            env = os.environ.get("VSYNTH_DIGESTS")
            self.root = Path(env) if env else (Path("exp/.digests") if Path("exp").is_dir() else None)
            self._resolved = True
        return self.root

    def _entry(self, kind: str, key: str) -> Path | None:
        root = self._dir()
        if root is None:
            return None
        h = hashlib.sha1(key.encode("utf-8", "surrogateescape")).hexdigest()
        return root / kind / h[:2] / f"{h}.json"

    def _read(self, kind: str, key: str):
        path = self._entry(kind, key)
        if path is None:
            return None
        try:
            entry = json.loads(path.read_bytes())
        except (OSError, ValueError):
            return None
        if not isinstance(entry, dict) or entry.get("version") != VERSION or entry.get("key") != key:
            return None
        return entry.get("value")

    def digest(self, path: str, st: os.stat_result) -> str:
        key = os.path.realpath(path)
        stamp = [st.st_ino, st.st_size, st.st_mtime_ns]
        if key not in self.digests:
            self.digests[key] = self._read("d", key)
        hit = self.digests[key]
        if isinstance(hit, list) and hit[:3] == stamp:
            return hit[3]
        digest = _hash_bytes(path)
        self.digests[key] = self.new["d", key] = stamp + [digest]
        return digest

    def signature(self, key: str):
        """The cached signature of ``key`` while every file it was made from is as it was, else None."""
        if key not in self.signatures:
            self.signatures[key] = self._read("s", key)
        hit = self.signatures[key]
        if not isinstance(hit, dict):
            return None
        for dep, stamp in hit["deps"]:
            if _stat_key(dep) != stamp:
                return None
        return hit["sig"]

    def keep(self, key: str, sig, deps: list[str]) -> None:
        self.signatures[key] = self.new["s", key] = {"sig": sig, "deps": [[d, _stat_key(d)] for d in deps]}

    def save(self) -> None:
        if not self.new or self._dir() is None:
            self.new = {}
            return
        with contextlib.suppress(OSError):
            for (kind, key), value in self.new.items():
                path = self._entry(kind, key)
                path.parent.mkdir(parents=True, exist_ok=True)
                # renamed into place, not synced: a cache entry lost or cut short in a crash reads as
                # absent (the file is read again), never as a wrong digest
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                tmp.write_text(json.dumps({"version": VERSION, "key": key, "value": value}, sort_keys=True))
                os.replace(tmp, path)
            old = Path("exp/.digests.json")  # the one-file cache of vsynth before this layout, where it was
            if not os.environ.get("VSYNTH_DIGESTS") and old.is_file():
                old.unlink()
                Path(str(old) + ".lock").unlink(missing_ok=True)
        self.new = {}


DIGESTS = _DigestCache()


def _hash_bytes(path: str | os.PathLike) -> str:
    from vsynth.utils.fileio import sha256_file

    return sha256_file(path)


def content(path: str) -> str:
    """The content digest of a file ("missing" when it is not there)."""
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    try:
        return DIGESTS.digest(path, st)
    except OSError:
        return "missing"


# ------------------------------------------------------------------------------ utterance tables

KEYED_NAMES = {"text", "utt2spk", "utt2num_frames", "utt2dur"}


def is_keyed(path: Path) -> bool:
    """An utterance-indexed table (``text``, ``utt2*``, ``*.scp``, ``*.ctm``)."""
    return path.name in KEYED_NAMES or path.suffix in (".scp", ".ctm")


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


def _key(raw: bytes) -> str:
    return raw.split(maxsplit=1)[0].decode("utf-8", "replace") if raw.strip() else ""


def keyed_signature(path: Path) -> dict:
    """``{"utts": {utt: hash of its lines (and, in an scp, of the content of its file)}}``."""
    lines: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        for raw in f:
            lines.setdefault(_key(raw), []).append(raw)
    targets = {utt: target for utt, target, _ in scp_entries(path)} if path.suffix == ".scp" else {}
    digests: dict[str, str] = {}
    out = {}
    for utt, rows in lines.items():
        h = hashlib.sha256(b"".join(rows))
        if utt in targets:
            target = targets[utt]
            if target not in digests:
                digests[target] = content(target)
            if digests[target] == "missing":
                out[utt] = "missing"  # its file is gone (compare: a change, except upstream)
                continue
            h.update(digests[target].encode())
        out[utt] = h.hexdigest()[:16]
    return {"utts": out}


def dropped_by_recipe(table: str | os.PathLike) -> set[str]:
    """Utterances the recipe's own stages dropped from the data dir that holds ``table``."""
    path = Path(table).parent / DROPPED
    try:
        return {line.split()[0] for line in path.read_text(encoding="utf-8").splitlines() if line.strip()}
    except OSError:
        return set()


def compare(path: str, recorded, now, upstream: bool = False) -> tuple[str, list[str]]:
    """("same" | "lost" | "changed", the lost utterances) of an input against its recorded signature.

    "lost": an utterance table that only lost utterances, none of them dropped by the recipe itself.
    ``upstream``: utterances whose file (in an scp) is gone are not a change."""
    if recorded == now:
        return "same", []
    if isinstance(recorded, dict) and isinstance(now, dict) and set(recorded) == set(now) == {"utts"}:
        rec, cur = recorded["utts"], now["utts"]
        if upstream:
            cur = {u: h for u, h in cur.items() if h != "missing"} or {u: rec.get(u) for u in cur if u in rec}
        if not cur or any(rec.get(u) != h for u, h in cur.items()):
            return "changed", []
        lost = sorted(set(rec) - set(cur))
        if lost:
            lost = sorted(set(lost) - dropped_by_recipe(path))
        return ("lost", lost) if lost else ("same", [])
    return ("same", []) if recorded == now else ("changed", [])


# ----------------------------------------------------------------------------------- signatures


def file_signature(path: Path) -> str | dict:
    """A file's signature, from the cache while the file (and, for an scp, each file it points at)
    keeps its inode, size and time."""
    key = os.path.abspath(path)
    cached = DIGESTS.signature(key)
    if cached is not None:
        return cached
    deps = [key]
    if is_keyed(path):
        sig = keyed_signature(path)
        if path.suffix == ".scp":
            deps += sorted({t for _, t, _ in scp_entries(path)})
    else:
        sig = _file_signature(path)
    DIGESTS.keep(key, sig, deps)
    return sig


def _file_signature(path: Path) -> str | dict:
    if path.suffix in (".yaml", ".yml"):
        from vsynth.utils.config import yaml_load

        try:
            parsed = yaml_load(path.read_text(encoding="utf-8"))
            return "settings:" + hashlib.sha256(json.dumps(parsed, sort_keys=True, default=str).encode()).hexdigest()
        except Exception:  # noqa: BLE001 - an unreadable config: its bytes (its loader will say what is wrong)
            pass
    return content(str(path))


def _skipped(name: str) -> bool:
    return name in SKIP_NAMES or (name.startswith(".") and (".tmp" in name or name.endswith(".info")))


_SIGNATURES: dict[str, object] = {}


def signature(path: str | os.PathLike, cached: bool = False) -> object:
    """A file's or directory's signature (see the module); ``cached`` reuses one computed earlier
    in this process (the checks of a chain read the same inputs several times)."""
    key = os.path.abspath(path)
    if cached and key in _SIGNATURES:
        return _SIGNATURES[key]
    p = Path(path)
    if p.is_dir():
        out = {}
        for root, dirs, files in os.walk(p):
            dirs[:] = sorted(d for d in dirs if not _skipped(d))
            for name in sorted(files):
                if not _skipped(name):
                    f = Path(root) / name
                    out[str(f.relative_to(p))] = file_signature(f) if f.suffix in (".yaml", ".yml") else content(str(f))
        sig: object = out
    elif p.is_file():
        sig = file_signature(p)
    else:
        sig = None
    _SIGNATURES[key] = sig
    return sig


def _forget_signature(path: str) -> None:
    _SIGNATURES.pop(os.path.abspath(path), None)


# ------------------------------------------------------------------------------------ producers


def _registry(directory: str) -> dict:
    try:
        table = json.loads((Path(directory) / REGISTRY).read_text(encoding="utf-8"))
        return table if isinstance(table, dict) else {}
    except (OSError, ValueError):
        return {}


def _register(marker: str, outputs: list[str]) -> None:
    """Record ``marker`` as the producer of each output, in a ``.producers`` beside it."""
    from vsynth.utils.fileio import write_text

    by_dir: dict[str, list[str]] = {}
    for out in outputs:
        out = os.path.abspath(out)
        by_dir.setdefault(os.path.dirname(out), []).append(os.path.basename(out))
    for directory, names in by_dir.items():
        with open(os.path.join(directory, REGISTRY + ".lock"), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            table = _registry(directory)
            rel = os.path.relpath(os.path.abspath(marker), directory)
            if all(table.get(n) == rel for n in names):
                continue
            table.update({n: rel for n in names})
            write_text(Path(directory) / REGISTRY, json.dumps(table, indent=1, sort_keys=True) + "\n")


def forget(path: str) -> bool:
    """Forget which stage wrote ``path`` (a file a person or another tool made in its place): its
    stage no longer lists it as an output, so what reads it takes it as a source. Whether a stage
    was recorded as writing it."""
    from vsynth.utils.fileio import write_text

    directory, name = os.path.split(os.path.abspath(path))
    table = _registry(directory)
    if name not in table:
        return False
    marker = os.path.normpath(os.path.join(directory, table.pop(name)))
    write_text(Path(directory) / REGISTRY, json.dumps(table, indent=1, sort_keys=True) + "\n")
    stamp = _load(marker)
    if stamp is not None:
        target = os.path.abspath(path)
        stamp["outputs"] = {p: v for p, v in stamp["outputs"].items() if os.path.abspath(p) != target}
        write_text(marker, json.dumps(stamp, indent=1, sort_keys=True) + "\n")
    return True


def _is_stamp(path: str) -> bool:
    """A marker this module wrote (of any version), or the record left by one a stage removed to
    redo its work; a ``.done`` of another tool (an empty touch file, a cache's note) is not."""
    if os.path.isfile(path + ".info") or _load(path) is not None:
        return True
    return _has_version(path)  # an older vsynth's marker (refused as such)


def _has_version(path: str) -> bool:
    try:
        stamp = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(stamp, dict) and "version" in stamp and "inputs" in stamp


def _reads(marker: str, path: str) -> bool:
    """Whether ``marker``'s stage lists ``path`` among its inputs (a file in its dir it read, not wrote)."""
    stamp = _load(marker) or _info(marker) or {}
    target = os.path.abspath(path)
    return any(os.path.abspath(p) == target for p in stamp.get("inputs", {}))


def producer_of(path: str, marker: str | None = None) -> str | None:
    """The marker of the stage that wrote ``path``: the one registered for it (or for a directory
    above it), else a ``.done`` in the nearest directory above it below the working directory;
    None for a source (the corpus, a config) or the stage's own marker."""
    own = os.path.abspath(marker) if marker else None
    top = os.path.abspath(".")
    cur = os.path.abspath(path)
    while True:
        if os.path.isdir(cur):
            implicit = os.path.join(cur, ".done")
            if _is_stamp(implicit) and not _reads(implicit, path):
                return None if implicit == own else implicit
        parent, name = os.path.split(cur)
        rel = _registry(parent).get(name)
        if rel is not None:
            found = os.path.normpath(os.path.join(parent, rel))
            return None if found == own else found
        if parent == cur or cur == top:
            return None
        cur = parent


# -------------------------------------------------------------------------------------- markers


_LOADED: dict[str, tuple[list | None, dict | None]] = {}


def _load(marker: str | os.PathLike) -> dict | None:
    key = os.path.abspath(marker)
    stat = _stat_key(key)
    hit = _LOADED.get(key)
    if hit is not None and hit[0] == stat and stat is not None:
        return hit[1]
    try:
        stamp = json.loads(Path(marker).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        stamp = None
    stamp = stamp if isinstance(stamp, dict) and stamp.get("version") == VERSION else None
    _LOADED[key] = (stat, stamp)
    return stamp


def _rel(path: str) -> str:
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def how_to_rerun(stamp: dict | None, marker: str) -> str:
    """The command that reruns the stage that writes ``marker``."""
    if stamp and stamp.get("stage") not in (None, ""):
        return f"rerun from stage {stamp['stage']}: ./run.sh --stage {stamp['stage']}"
    if stamp and stamp.get("command"):
        return f"rerun it: {stamp['command']}"
    return f"rerun the step that writes {_rel(marker)}"


def _who(stamp: dict | None, marker: str) -> str:
    if stamp and stamp.get("stage") not in (None, ""):
        return f"stage {stamp['stage']} ({_rel(marker)})"
    return _rel(marker)


def _inputs_reason(stamp: dict, upstream: bool = False) -> tuple[str | None, list[tuple[str, list[str]]]]:
    """Why a marker's recorded inputs no longer hold (None when they do), and the inputs that only
    lost utterances (a per-utterance stage drops them rather than redoing). ``upstream``: judging a
    stage before the one about to run, where an input that is gone (a corpus moved away, a test
    set's videos deleted once tracked) does not make what it made wrong; only a changed one does."""
    losses = []
    for path, recorded in stamp.get("inputs", {}).items():
        now = signature(path, cached=True)
        if now is None and upstream:
            continue
        if now is None:
            return f"input {path} went missing", []
        verdict, lost = compare(path, recorded, now, upstream)
        if verdict == "changed":
            return f"input {path} changed", []
        if verdict == "lost":
            if not stamp.get("per_utterance"):
                shown = ", ".join(lost[:3]) + (" ..." if len(lost) > 3 else "")
                return f"input {path} lost {len(lost)} utterance(s) ({shown}): the set changed", []
            losses.append((path, lost))
    return None, losses


def _outputs_reason(stamp: dict, upstream: bool = False) -> str | None:
    """Why a stage's recorded outputs no longer hold, as what follows "which" (None when they do).
    ``upstream``: an output that is gone is the business of the stage that reads it (it says so)."""
    for path, recorded in stamp.get("outputs", {}).items():
        if not os.path.exists(path) and upstream:
            continue
        if not os.path.exists(path):
            return f"wrote {path}, which has gone missing (damaged)"
        if recorded == "dir":
            continue
        now = signature(path, cached=True)
        verdict, _ = compare(path, recorded, now, upstream)
        if verdict == "changed":
            return (
                f"wrote {path}, which was changed or damaged since (damaged; a file made in its place on "
                f"purpose is adopted with: python3 -m vsynth.bin.stamp forget {path})"
            )
    return None


class Chain:
    """The checks of one process, each marker judged once."""

    def __init__(self):
        self.judged: dict[str, tuple[str, str] | None] = {}

    def current(self, marker: str) -> tuple[str, str] | None:
        """None when ``marker``'s stage is finished and current, all the way up its chain; else
        (the marker of the earliest stage at fault, what is wrong with it)."""
        marker = os.path.abspath(marker)
        if marker in self.judged:
            return self.judged[marker]
        self.judged[marker] = None  # a loop in the chain is not a fault of its own
        verdict = self._judge(marker)
        self.judged[marker] = verdict
        return verdict

    def _judge(self, marker: str) -> tuple[str, str] | None:
        if not os.path.isfile(marker):
            return marker, "has not finished (never run to its end, or stopped mid-run)"
        stamp = _load(marker)
        if stamp is None:
            return marker, "has a marker from an older vsynth or a damaged one"
        faults = []
        for path, prod in stamp.get("producers", {}).items():
            fault = self.current(prod["marker"])
            if fault is not None:
                faults.append(fault)
                continue
            now = _load(prod["marker"])
            if now is None or now.get("run") != prod.get("run"):
                who = _who(now, prod["marker"])
                faults.append((marker, f"was made from an earlier run of {who} (its input {path})"))
        if faults:
            return earliest(faults)
        reason, losses = _inputs_reason(stamp, upstream=True)
        if reason is None and losses:
            path, lost = losses[0]
            shown = ", ".join(lost[:3]) + (" ..." if len(lost) > 3 else "")
            reason = f"input {path} lost {len(lost)} utterance(s) ({shown}; a rerun drops them)"
        if reason is not None:
            return marker, "ran before its " + reason
        reason = _outputs_reason(stamp, upstream=True)
        if reason is not None:
            return marker, reason
        return None


def _chained() -> bool:
    """Whether the chain is checked (``VSYNTH_CHECK_CHAIN=false``: a step's own marker alone)."""
    return os.environ.get("VSYNTH_CHECK_CHAIN", "true") != "false"


def _stage_number(marker: str) -> float:
    stamp = _load(marker) or _info(marker) or {}
    try:
        return float(stamp.get("stage"))
    except (TypeError, ValueError):
        return float("inf")


def earliest(faults: list[tuple[str, str]]) -> tuple[str, str]:
    """The fault of the earliest stage (by stage number; the first found where none is known):
    rerunning from it redoes the others."""
    return min(faults, key=lambda f: _stage_number(f[0]))


def _producers(marker: str, inputs: list[str]) -> dict[str, str]:
    out = {}
    for path in inputs:
        prod = producer_of(path, marker)
        if prod is not None:
            out[path] = prod
    return out


def refusal(marker: str, inputs: list[str], chain: Chain | None = None) -> str | None:
    """The one line that refuses the stage, when something it reads is not finished and current."""
    chain = chain or Chain()
    faults, read_as = [], {}
    for path, prod in _producers(marker, inputs).items():
        fault = chain.current(prod)
        if fault is not None and fault not in read_as:
            faults.append(fault)
            read_as[fault] = (path, prod)
    if not faults:
        return None
    culprit, why = earliest(faults)
    path, prod = read_as[(culprit, why)]
    stamp = _load(culprit) or _info(culprit)
    via = "comes from" if os.path.abspath(culprit) == os.path.abspath(prod) else "depends on"
    who = _who(stamp, culprit)
    return f"refusing to run: its input {path} {via} {who}, which {why}; {how_to_rerun(stamp, culprit)}"


def _info(marker: str) -> dict | None:
    try:
        return json.loads(Path(marker + ".info").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def check(marker: str | os.PathLike, inputs: list[str], options: str = "", say=print) -> tuple[int, str | None]:
    """(UP_TO_DATE | REDO | REFUSE, the reason) of a stage about to run."""
    marker = str(marker)
    inputs = list(dict.fromkeys(inputs))  # an input named twice is one input
    chained = _chained()
    refused = refusal(marker, inputs, Chain()) if chained else None
    if refused is not None:
        return REFUSE, refused
    if not os.path.isfile(marker):
        _started(marker, inputs)
        return REDO, "not done yet"
    stamp = _load(marker)
    if stamp is None:
        return REDO, f"{marker} was written by an older vsynth or is damaged"
    if stamp.get("options", "") != options:
        return REDO, f"its options changed ({stamp.get('options', '')!r} -> {options!r})"
    recorded = stamp.get("inputs", {})
    if sorted(recorded) != sorted(inputs):
        return REDO, "its list of inputs changed"
    producers = _producers(marker, inputs) if chained else {}
    old = stamp.get("producers", {}) if chained else {}
    for path in inputs:
        now_prod = producers.get(path)
        before = old.get(path)
        if (now_prod is None) != (before is None):
            return REDO, f"the stage that writes its input {path} changed"
        if now_prod is not None:
            current = _load(now_prod)
            moved = os.path.abspath(before["marker"]) != os.path.abspath(now_prod)
            if moved or current.get("run") != before.get("run"):
                return REDO, f"{_who(current, now_prod)} was redone since (its input {path})"
    reason, losses = _inputs_reason(stamp)
    if reason is not None:
        return REDO, reason
    reason = _outputs_reason(stamp)
    if reason is not None:
        return REDO, "it " + reason.split(" (damaged")[0] + " (damaged)"
    if losses:
        _drop(marker, stamp, losses, say)
    return UP_TO_DATE, None


def _started(marker: str, inputs: list[str]) -> None:
    """Leave ``<marker>.info`` (stage, command, inputs) as the stage starts its work: until its
    marker is written, what reads the files under the marker's dir is told the stage has not
    finished, and which command reruns it."""
    from vsynth.utils.fileio import write_text

    with contextlib.suppress(OSError):
        Path(marker).parent.mkdir(parents=True, exist_ok=True)
        info = {"stage": os.environ.get("VSYNTH_STAGE", ""), "command": _command(), "inputs": inputs}
        write_text(marker + ".info", json.dumps(info) + "\n")


def _drop(marker: str, stamp: dict, losses: list[tuple[str, list[str]]], say) -> None:
    """A per-utterance stage whose inputs lost utterances: remove them from its output tables and
    re-mark it (the same run: what remains was made by it)."""
    from vsynth.utils.fileio import write_text

    lost = sorted({u for _, us in losses for u in us})
    for path in stamp.get("outputs", {}):
        p = Path(path)
        if p.is_file() and is_keyed(p):
            with open(p, "rb") as f:
                rows = f.readlines()
            kept = [r for r in rows if _key(r) not in set(lost)]
            if len(kept) != len(rows):
                if not kept:
                    raise StampError(f"{path}: dropping {len(lost)} utterance(s) would leave it empty")
                with open(p, "wb") as f:
                    f.writelines(kept)
                _forget_signature(path)
    stamp["inputs"] = {path: signature(path) for path in stamp["inputs"]}
    stamp["outputs"] = {
        path: ("dir" if rec == "dir" else signature(path)) for path, rec in stamp["outputs"].items()
    }
    write_text(marker, json.dumps(stamp, indent=1, sort_keys=True) + "\n")
    shown = ", ".join(lost[:5]) + (" ..." if len(lost) > 5 else "")
    say(
        f"{marker}: {len(lost)} utterance(s) left its inputs ({shown}): dropped from its outputs, nothing redone "
        "(its outputs are per utterance)"
    )


# ------------------------------------------------------------------------------- verifying output


def _record_end(f, offset: int) -> int | None:
    """The end of the Kaldi binary record at ``offset`` (None where its type is not known here)."""
    f.seek(offset)
    head = f.read(2)
    if head != b"\0B":
        return None
    kind = f.read(3)
    sizes = {b"FM ": 4, b"DM ": 8, b"FV ": 4, b"DV ": 8}
    if kind not in sizes:
        return None
    if kind.endswith(b"M "):
        raw = f.read(10)
        if len(raw) < 10 or raw[0] != 4 or raw[5] != 4:
            return -1
        rows, cols = struct.unpack("<i", raw[1:5])[0], struct.unpack("<i", raw[6:10])[0]
        return offset + 2 + 3 + 10 + rows * cols * sizes[kind]
    raw = f.read(5)
    if len(raw) < 5 or raw[0] != 4:
        return -1
    return offset + 2 + 3 + 5 + struct.unpack("<i", raw[1:5])[0] * sizes[kind]


def verify_output(path: str) -> None:
    """Raise StampError unless ``path`` exists, is not empty and (an scp) points at complete records."""
    p = Path(path)
    if p.is_dir():
        return
    if not p.is_file():
        raise StampError(f"output {path} was not written")
    if p.stat().st_size == 0:
        raise StampError(f"output {path} is empty")
    if p.suffix != ".scp":
        return
    handles: dict[str, object] = {}
    try:
        for utt, target, offset in scp_entries(p):
            if target not in handles:
                if not os.path.isfile(target):
                    raise StampError(f"{target}, named in output {path}, does not exist")
                handles[target] = open(target, "rb")  # noqa: SIM115 - closed below
            f = handles[target]
            size = os.fstat(f.fileno()).st_size
            if offset is None:
                continue
            if offset >= size:
                raise StampError(
                    f"{target}, named in output {path}, is cut short: {size} bytes, the record of {utt} is at {offset}"
                )
            end = _record_end(f, offset)
            if end is not None and (end < 0 or end > size):
                raise StampError(
                    f"{target}, named in output {path}: the record of {utt} at offset {offset} is cut short "
                    f"(the archive has {size} bytes)"
                )
    finally:
        for f in handles.values():
            f.close()


def _command() -> str:
    """The command line of the step that marks (the parent of this process), where it can be read."""
    try:
        raw = Path(f"/proc/{os.getppid()}/cmdline").read_bytes()
    except OSError:
        return ""
    args = [a.decode("utf-8", "replace") for a in raw.split(b"\0") if a]
    if args and os.path.basename(args[0]) in ("bash", "sh"):
        args = args[1:]
    import shlex

    return " ".join(shlex.quote(a) for a in args)


def _run_id(outputs: dict, inputs: list[str], options: str) -> str:
    """What the stage's consumers depend on: a digest of its outputs' content (directories whole),
    so that a stage redone to the very same bytes does not redo what reads it; a stage that names
    no output file is identified by its inputs and options."""
    made = {p: (signature(p) if sig == "dir" else sig) for p, sig in outputs.items()}
    if not outputs:
        made = {"inputs": {p: signature(p, cached=True) for p in inputs}, "options": options}
    return hashlib.sha256(json.dumps(made, sort_keys=True, default=str).encode()).hexdigest()[:32]


def write(
    marker: str | os.PathLike, inputs: list[str], outputs: list[str], options: str = "", per_utterance: bool = False
) -> None:
    """Verify the outputs, then write the marker atomically and register it as their producer."""
    from vsynth.utils.fileio import write_text

    marker = str(marker)
    for path in outputs:
        verify_output(path)
    inputs = list(dict.fromkeys(inputs))
    missing = [p for p in inputs if not os.path.exists(p)]
    if missing:
        raise StampError(f"input {missing[0]} disappeared while the stage ran")
    producers = {}
    chained = _chained()
    for path, prod in _producers(marker, inputs).items():
        stamp = _load(prod)
        if stamp is None and not chained:
            continue
        if stamp is None:
            raise StampError(f"input {path}: the stage that writes it ({prod}) did not finish while this one ran")
        producers[path] = {"marker": os.path.relpath(prod), "run": stamp.get("run")}
    outputs_sig = {p: signature(p) if not Path(p).is_dir() else "dir" for p in outputs}
    stamp = {
        "version": VERSION,
        "run": _run_id(outputs_sig, inputs, options),
        "stage": os.environ.get("VSYNTH_STAGE", ""),
        "command": _command(),
        "per_utterance": per_utterance,
        "options": options,
        "inputs": {p: signature(p) for p in inputs},
        "outputs": outputs_sig,
        "producers": producers,
    }
    text = json.dumps(stamp, indent=1, sort_keys=True) + "\n"
    write_text(marker, text)
    # What a consumer names when this marker is gone (the stage removes it before redoing).
    info = {"stage": stamp["stage"], "command": stamp["command"], "inputs": list(stamp["inputs"])}
    write_text(marker + ".info", json.dumps(info) + "\n")
    _register(marker, [o for o in outputs])

"""Kaldi-style data directories: validation, repair (intersection), splitting and filtering.

A data dir holds per-utterance tables (``video.scp``, ``wav.scp``, ``text``, ``utt2spk``,
``utt2num_frames``, ``feats.scp`` ...), ``spk2utt``, an optional ``frame_rate`` and alignment
files (``*.ctm``). Every list is sorted in C order and every utterance-indexed file covers the same
utterances as ``utt2spk``. Where ``feats.scp`` is present, ``feat_dim`` declares its dimension
(stage 3 writes both) and every reader checks the matrices against it.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from vsynth.data.ctm import CtmError, read_ctm
from vsynth.phones import PHONE_TO_ID
from vsynth.utils.fileio import TableError, c_sorted, read_table, write_table, write_text, write_text_if_changed

REQUIRED = ("video.scp", "text", "utt2spk", "spk2utt")
# Utterance-indexed tables that are not scp files.
UTT_TABLES = ("text", "utt2spk", "utt2num_frames", "utt2dur")
# Files whose values are file paths (scp-like, no pipes allowed).
PATH_TABLES = ("video.scp", "wav.scp")
SINGLE_VALUE = ("frame_rate", "feat_dim")  # the streams' rate (frames per second) and dimension
# Alignment files whose symbols must be in the 41-phone set.
PHONE_CTMS = ("phones.ctm",)
CTM_TOLERANCE_S = 1e-3  # overlap allowed between consecutive CTM segments (rounding)


def utt_table_names(data: Path) -> list[str]:
    """Every utterance-indexed table present in ``data``."""
    names = {p.name for p in data.iterdir() if p.is_file() and p.suffix == ".scp"}
    names |= {n for n in UTT_TABLES if (data / n).is_file()}
    return c_sorted(names)


def ctm_names(data: Path) -> list[str]:
    return c_sorted(p.name for p in data.iterdir() if p.is_file() and p.suffix == ".ctm")


@dataclass
class Report:
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors


def _check_sorted_unique(path: Path, keys: list[str], report: Report) -> None:
    seen: set[str] = set()
    for i, key in enumerate(keys):
        if key in seen:
            report.errors.append(f"{path}: duplicate key '{key}' (line {i + 1})")
            return
        seen.add(key)
        if i and keys[i - 1].encode() > key.encode():
            report.errors.append(
                f"{path}: not sorted in C order at line {i + 1} ('{keys[i - 1]}' before '{key}'); "
                "sort with LC_ALL=C sort or run utils/fix_data_dir.sh"
            )
            return


def validate_data_dir(data: str | os.PathLike, check_files: bool = True, need_video: bool = True) -> Report:
    """Check a data dir against the contracts above; the report lists every problem found."""
    data = Path(data)
    report = Report()
    if not data.is_dir():
        report.errors.append(f"{data}: not a directory")
        return report
    required = [r for r in REQUIRED if need_video or r != "video.scp"]
    for name in required:
        if not (data / name).is_file():
            report.errors.append(f"{data}: required file {name} is missing")
    if report.errors:
        return report

    tables: dict[str, list[tuple[str, str]]] = {}
    for name in utt_table_names(data) + ["spk2utt"]:
        try:
            tables[name] = read_table(data / name)
        except TableError as e:
            report.errors.append(str(e))
            continue
        _check_sorted_unique(data / name, [k for k, _ in tables[name]], report)
    if not report.ok:
        return report

    utt2spk = dict(tables["utt2spk"])
    if not utt2spk:
        report.errors.append(f"{data}/utt2spk: no utterances")
        return report
    for utt, spk in utt2spk.items():
        if len(spk.split()) != 1:
            report.errors.append(f"{data}/utt2spk: utterance {utt} has more than one speaker field")
        elif not utt.startswith(spk):
            report.errors.append(f"{data}/utt2spk: utterance id {utt} does not start with its speaker id {spk}")
    spk2utt = {spk: utts.split() for spk, utts in tables["spk2utt"]}
    expected: dict[str, list[str]] = {}
    for utt, spk in utt2spk.items():
        expected.setdefault(spk, []).append(utt)
    if spk2utt != {s: c_sorted(u) for s, u in expected.items()}:
        report.errors.append(
            f"{data}/spk2utt does not agree with utt2spk; regenerate it with utils/utt2spk_to_spk2utt.sh"
        )

    utts = set(utt2spk)
    for name, rows in tables.items():
        if name in ("utt2spk", "spk2utt"):
            continue
        keys = {k for k, _ in rows}
        missing, extra = c_sorted(utts - keys), c_sorted(keys - utts)
        if missing:
            report.errors.append(f"{data}/{name}: {len(missing)} utterance(s) of utt2spk missing, e.g. {missing[0]}")
        if extra:
            report.errors.append(f"{data}/{name}: {len(extra)} utterance(s) not in utt2spk, e.g. {extra[0]}")
        for key, value in rows:
            if name in PATH_TABLES or name.endswith(".scp"):
                if value.endswith("|") or value.startswith("|") or " | " in value:
                    report.errors.append(f"{data}/{name}: utterance {key}: pipes are not allowed in scp files")
                    break
                path = value.rsplit(":", 1)[0] if name not in PATH_TABLES and ":" in value else value
                if not os.path.isabs(path):
                    report.errors.append(f"{data}/{name}: utterance {key}: path '{path}' is not absolute")
                    break
                if check_files and not os.path.exists(path):
                    report.errors.append(f"{data}/{name}: utterance {key}: file {path} does not exist")
            elif name == "utt2num_frames":
                if not (value.isdigit() and int(value) > 0):
                    report.errors.append(f"{data}/{name}: utterance {key}: '{value}' is not a positive integer")
                    break
            elif name == "utt2dur":
                try:
                    ok = float(value) > 0
                except ValueError:
                    ok = False
                if not ok:
                    report.errors.append(f"{data}/{name}: utterance {key}: '{value}' is not a positive duration")
                    break

    if (data / "frame_rate").is_file():
        text = (data / "frame_rate").read_text().split()
        try:
            rate = float(text[0]) if len(text) == 1 else float("nan")
        except ValueError:
            rate = float("nan")
        if not (math.isfinite(rate) and rate > 0):
            report.errors.append(f"{data}/frame_rate: expected one positive number, got '{' '.join(text)}'")

    if (data / "feats.scp").is_file():
        try:
            dim = feat_dim(data)
        except ValueError as e:
            report.errors.append(str(e))
        else:
            if check_files and report.ok:
                from vsynth.utils.kaldi_io import iter_scp

                try:
                    next(iter_scp(data / "feats.scp", dim))  # the first matrix: readable, of the declared size
                except ValueError as e:
                    report.errors.append(str(e))

    for name in ctm_names(data):
        _validate_ctm(data / name, utts, name in PHONE_CTMS, report)
    return report


def feat_dim(data: str | os.PathLike) -> int:
    """The declared dimension of a data dir's ``feats.scp`` (its ``feat_dim`` file)."""
    path = Path(data) / "feat_dim"
    if not path.is_file():
        raise ValueError(f"{path}: missing: a data dir with feats.scp declares its dimension (stage 3 writes it)")
    text = path.read_text(encoding="utf-8", errors="replace").split()
    if len(text) != 1 or not text[0].isdigit() or int(text[0]) < 1:
        raise ValueError(f"{path}: expected one positive integer, got '{' '.join(text)}'")
    return int(text[0])


def stream_rate(path: str | os.PathLike) -> float:
    """The frame rate of the stream of a feats.scp (or of another file of its dir, e.g. a DV model):
    the ``frame_rate`` beside it, as in a data dir. A stream without one is refused: every stage
    writes it, so its absence means an old layout."""
    d = Path(path).parent
    if not (d / "frame_rate").is_file():
        raise ValueError(
            f"{d}/frame_rate: missing beside {Path(path).name}: written by an older vsynth; rerun the stage "
            "that made it (./run.sh --help lists them)"
        )
    return read_frame_rate(d)


def write_frame_rate(directory: str | os.PathLike, rate: float) -> None:
    """``<directory>/frame_rate``, beside the stream written there."""

    write_text(Path(directory) / "frame_rate", f"{rate:g}\n")


def stream_frame_rate(data: str | os.PathLike, stated: float | None, where: str) -> float:
    """The frame rate of a data dir's AAM stream, which a model trained on it takes as its own; a
    rate ``stated`` in the model's config (``where``) must agree with it."""
    rate = read_frame_rate(data)
    if stated is not None and abs(stated - rate) > 1e-9:
        raise ValueError(f"{where}: frame_rate {stated:g}, but {Path(data) / 'frame_rate'} says {rate:g}; leave it out")
    return rate


def read_frame_rate(data: str | os.PathLike) -> float:
    """A data dir's ``frame_rate`` (frames per second), checked."""
    path = Path(data) / "frame_rate"
    if not path.is_file():
        raise ValueError(f"{path}: missing")
    text = path.read_text(encoding="utf-8", errors="replace").split()
    try:
        rate = float(text[0]) if len(text) == 1 else float("nan")
    except ValueError:
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"{path}: expected one positive number, got '{' '.join(text)}'")
    return rate


def _validate_ctm(path: Path, utts: set[str], phone_symbols: bool, report: Report) -> None:
    try:
        ctm = read_ctm(path)
    except CtmError as e:
        report.errors.append(str(e))
        return
    order = list(ctm)
    _check_sorted_unique(path, order, report)  # each utterance's lines must be contiguous and sorted
    missing, extra = c_sorted(utts - set(ctm)), c_sorted(set(ctm) - utts)
    if missing:
        report.errors.append(f"{path}: {len(missing)} utterance(s) of utt2spk have no segments, e.g. {missing[0]}")
    if extra:
        report.errors.append(f"{path}: {len(extra)} utterance(s) not in utt2spk, e.g. {extra[0]}")
    for utt, segs in ctm.items():
        for a, b in zip(segs, segs[1:]):
            if b.start < a.end - CTM_TOLERANCE_S:
                report.errors.append(
                    f"{path}: utterance {utt}: segment '{b.symbol}' at {b.start:.3f}s overlaps or precedes "
                    f"'{a.symbol}' ending at {a.end:.3f}s"
                )
                break
        if phone_symbols:
            bad = [s.symbol for s in segs if s.symbol not in PHONE_TO_ID]
            if bad:
                report.errors.append(f"{path}: utterance {utt}: symbol '{bad[0]}' is not in the 41-phone set")


def utt2spk_to_spk2utt(utt2spk: dict[str, str]) -> list[tuple[str, str]]:
    spk2utt: dict[str, list[str]] = {}
    for utt, spk in utt2spk.items():
        spk2utt.setdefault(spk, []).append(utt)
    return [(spk, " ".join(c_sorted(u))) for spk, u in spk2utt.items()]


def _copy_subset(src: Path, dst: Path, keep: set[str]) -> None:
    """Write into ``dst`` every file of ``src`` restricted to the utterances in ``keep``."""
    dst.mkdir(parents=True, exist_ok=True)
    for name in utt_table_names(src):
        rows, seen = [], set()
        for k, v in read_table(src / name, allow_empty_value=True):
            if k in keep and k not in seen:  # a repeated line (fix_data_dir keeps only identical ones) once
                rows.append((k, v))
                seen.add(k)
        write_table(dst / name, rows)
    for name in ctm_names(src):
        with open(src / name, encoding="utf-8") as fin:
            lines = [line for line in fin if line.split(maxsplit=1)[0] in keep]
        lines.sort(key=lambda line: line.split(maxsplit=1)[0].encode())  # stable: time order kept
        write_text_if_changed(dst / name, "".join(lines))
    for name in SINGLE_VALUE:
        if (src / name).is_file() and src != dst:
            write_text_if_changed(dst / name, (src / name).read_text(encoding="utf-8"))
    utt2spk = {k: v for k, v in read_table(dst / "utt2spk")}
    write_table(dst / "spk2utt", utt2spk_to_spk2utt(utt2spk))


def subset_data_dir(src: str | os.PathLike, dst: str | os.PathLike, keep: set[str]) -> int:
    """Copy the utterances in ``keep`` from ``src`` to a new data dir ``dst``; returns their number."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise ValueError(f"{src}: source and destination are the same")
    _copy_subset(src, dst, keep)
    return len(read_table(dst / "utt2spk"))


def fix_data_dir(data: str | os.PathLike, log=None) -> tuple[int, int]:
    """Keep the utterances present in every table and alignment file; sort everything.

    The originals go to ``<data>/.backup/``. Returns (kept, removed); ``log`` (a print-like
    function) is told which utterances went for a key repeated with different values.
    """
    data = Path(data)
    if not (data / "utt2spk").is_file():
        raise FileNotFoundError(f"{data}/utt2spk: required file is missing")
    keep: set[str] | None = None
    ambiguous: set[str] = set()
    for name in utt_table_names(data):
        # A line without a value (a text without words) makes the utterance unusable; so does a key
        # repeated with different values (which line is right is unknown). A repeated identical line
        # is kept once.
        values: dict[str, str] = {}
        for k, v in read_table(data / name, allow_empty_value=True):
            if k in values and values[k] != v:
                ambiguous.add(k)
            values.setdefault(k, v)
        keys = {k for k, v in values.items() if v}
        keep = keys if keep is None else keep & keys
    for name in ctm_names(data):
        keys = set(read_ctm(data / name))
        keep = keys if keep is None else keep & keys
    assert keep is not None
    if ambiguous and log is not None:
        log(
            f"{data}: {len(ambiguous)} utterance(s) listed twice with different values removed, "
            f"e.g. {c_sorted(ambiguous)[0]}"
        )
    keep -= ambiguous
    before = len({k for k, _ in read_table(data / "utt2spk", allow_empty_value=True)})
    backup = data / ".backup"
    backup.mkdir(exist_ok=True)
    for name in utt_table_names(data) + ctm_names(data) + ["spk2utt"]:
        if (data / name).is_file():
            shutil.copyfile(data / name, backup / name)
    _copy_subset(data, data, keep)
    return len(keep), before - len(keep)


def split_data_dir(data: str | os.PathLike, num_jobs: int) -> Path:
    """Split into ``<data>/split<N>/{1..N}`` by contiguous, balanced runs of utterances."""
    data = Path(data)
    utts = [k for k, _ in read_table(data / "utt2spk")]
    if num_jobs < 1:
        raise ValueError(f"number of splits must be positive, got {num_jobs}")
    if num_jobs > len(utts):
        raise ValueError(f"{data}: cannot split {len(utts)} utterances into {num_jobs} parts")
    out = data / f"split{num_jobs}"
    inputs = [data / n for n in utt_table_names(data) + ctm_names(data)]
    stamp = out / ".done"
    if stamp.is_file() and all(stamp.stat().st_mtime >= p.stat().st_mtime for p in inputs):
        return out
    for job in range(num_jobs):
        lo = job * len(utts) // num_jobs
        hi = (job + 1) * len(utts) // num_jobs
        _copy_subset(data, out / str(job + 1), set(utts[lo:hi]))
    stamp.touch()
    return out


def filter_lines(id_list: list[str], lines: list[str], exclude: bool = False) -> list[str]:
    """Keep the lines whose first field is (or, with ``exclude``, is not) in ``id_list``."""
    ids = set(id_list)
    out = []
    for line in lines:
        fields = line.split(maxsplit=1)
        key = fields[0] if fields else ""
        if (key in ids) != exclude:
            out.append(line)
    return out

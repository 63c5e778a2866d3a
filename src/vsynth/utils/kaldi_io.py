"""Kaldi archives through kaldiio, written atomically with absolute paths in the scp."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from vsynth.utils.fileio import atomic_path, read_table


def write_ark(stem: str | os.PathLike, items: Iterable[tuple[str, np.ndarray]]) -> Path:
    """Write ``<stem>.ark`` and ``<stem>.scp``; returns the scp path. Both appear only when complete."""
    import kaldiio

    stem = Path(stem)
    ark, scp = stem.with_suffix(".ark"), stem.with_suffix(".scp")
    with atomic_path(ark) as tmp_ark, atomic_path(scp) as tmp_scp:
        try:
            with kaldiio.WriteHelper(f"ark,scp:{tmp_ark},{tmp_scp}") as writer:
                for utt, mat in items:
                    writer(utt, check_matrix(mat, str(ark), utt))
        except OSError as e:  # a full disk: name the archive, not the temporary file
            if e.filename:
                raise
            raise OSError(e.errno, f"{e.strerror or e} writing", str(ark)) from e
        # kaldiio writes the temporary ark's name into the scp; point it at the final one.
        tmp_scp.write_text(tmp_scp.read_text().replace(str(tmp_ark), str(ark.resolve())))
    return scp


class ArchiveError(ValueError):
    """An archive that cannot be read or holds what its stream forbids; names the scp and utterance."""


def check_matrix(mat: np.ndarray, where: str, utt: str, dim: int | None = None, finite: bool = True) -> np.ndarray:
    """``mat`` if it has ``dim`` columns (when given) and only finite values, else ArchiveError naming
    ``where`` (the archive), the utterance and the first offending frame."""
    mat = np.asarray(mat)
    if dim is not None:
        cols = mat.shape[1] if mat.ndim == 2 else None
        if cols != dim:
            shape = "x".join(map(str, mat.shape))
            raise ArchiveError(f"{where}: utterance {utt}: expected {dim} dimensions per frame, found a {shape} matrix")
    if finite and mat.dtype.kind == "f" and not np.isfinite(mat).all():
        bad = np.flatnonzero(~np.isfinite(mat.reshape(len(mat), -1)).all(axis=1))
        raise ArchiveError(
            f"{where}: utterance {utt}: non-finite values (NaN or inf) at frame {int(bad[0])}"
            + (f" and {len(bad) - 1} more frame(s)" if len(bad) > 1 else "")
        )
    return mat


def iter_scp(scp: str | os.PathLike, dim: int | None = None, finite: bool = True) -> Iterator[tuple[str, np.ndarray]]:
    """The matrices of an scp in file order, each read and checked (dimension, finiteness); a
    missing, truncated or corrupt archive raises ArchiveError naming the scp, utterance and file."""

    scp = str(scp)
    if not os.path.isfile(scp):
        raise ArchiveError(f"{scp}: no such scp file")
    for utt, location in read_table(scp):
        yield utt, check_matrix(_read_location(scp, utt, location), scp, utt, dim, finite)


def load_scp(scp: str | os.PathLike, dim: int | None = None, finite: bool = True) -> dict[str, np.ndarray]:
    """``{utt: matrix}`` of an scp, every matrix read and checked as ``iter_scp`` does."""
    out: dict[str, np.ndarray] = {}
    for utt, mat in iter_scp(scp, dim, finite):
        if utt in out:
            raise ArchiveError(f"{scp}: utterance {utt} appears twice")
        out[utt] = mat
    return out


def _read_location(scp: str, utt: str, location: str) -> np.ndarray:
    import kaldiio

    path = location.rsplit(":", 1)[0] if ":" in location else location
    if not os.path.isfile(path):
        raise ArchiveError(f"{scp}: utterance {utt}: archive {path} does not exist")
    try:
        return np.asarray(kaldiio.load_mat(location))
    except Exception as e:  # kaldiio raises many kinds (ValueError, EOFError, struct.error) on bad bytes
        size = os.path.getsize(path)
        raise ArchiveError(
            f"{scp}: utterance {utt}: cannot read {location} (archive of {size} bytes: truncated or corrupt?"
            f" {type(e).__name__}: {e})"
        ) from None


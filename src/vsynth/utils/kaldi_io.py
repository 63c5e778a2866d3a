"""Kaldi archives through kaldiio, written atomically with absolute paths in the scp."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from vsynth.utils.fileio import atomic_path


def write_ark(stem: str | os.PathLike, items: Iterable[tuple[str, np.ndarray]]) -> Path:
    """Write ``<stem>.ark`` and ``<stem>.scp``; returns the scp path. Both appear only when complete."""
    import kaldiio

    stem = Path(stem)
    ark, scp = stem.with_suffix(".ark"), stem.with_suffix(".scp")
    with atomic_path(ark) as tmp_ark, atomic_path(scp) as tmp_scp:
        with kaldiio.WriteHelper(f"ark,scp:{tmp_ark},{tmp_scp}") as writer:
            for utt, mat in items:
                writer(utt, mat)
        # kaldiio writes the temporary ark's name into the scp; point it at the final one.
        tmp_scp.write_text(tmp_scp.read_text().replace(str(tmp_ark), str(ark.resolve())))
    return scp

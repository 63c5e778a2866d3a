"""Time-marked conversation files: ``<utt> <channel> <start-s> <dur-s> <symbol>`` per line."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Iterable

from vsynth.utils.fileio import atomic_write


@dataclass(frozen=True)
class Segment:
    start: float  # seconds
    end: float  # seconds
    symbol: str

    @property
    def duration(self) -> float:
        return self.end - self.start


def overlapping(segments: list[Segment], start: float, end: float, eps: float = 1e-9) -> list[int]:
    """Indices of the segments that overlap [start, end) by more than ``eps`` seconds."""
    return [i for i, s in enumerate(segments) if s.end > start + eps and s.start < end - eps]


class CtmError(ValueError):
    """A malformed CTM; the message names the file, line and utterance."""


def read_ctm(path: str | os.PathLike) -> dict[str, list[Segment]]:
    """Read a CTM into ``{utt: [Segment, ...]}``, keeping file order within each utterance."""
    with open(path, encoding="utf-8") as f:
        return parse_ctm_lines(f, path)


def parse_ctm_lines(lines: Iterable[str], where: str | os.PathLike = "CTM") -> dict[str, list[Segment]]:
    """:func:`read_ctm` of CTM lines in hand (errors name ``where``, the line and the utterance)."""
    out: dict[str, list[Segment]] = {}
    for lineno, line in enumerate(lines, 1):
        parts = line.split()
        if len(parts) != 5:
            raise CtmError(
                f"{where}:{lineno}: expected 5 fields '<utt> <channel> <start> <dur> <symbol>', got {len(parts)}"
            )
        utt, _channel, start_s, dur_s, symbol = parts
        try:
            start, dur = float(start_s), float(dur_s)
        except ValueError:
            raise CtmError(f"{where}:{lineno}: utterance {utt}: start/duration are not numbers") from None
        if start < 0 or dur <= 0:
            raise CtmError(f"{where}:{lineno}: utterance {utt}: negative start or non-positive duration")
        out.setdefault(utt, []).append(Segment(start, start + dur, symbol))
    return out


def as_written(utt: str, segments: Iterable[Segment], decimals: int = 2) -> list[Segment]:
    """``segments`` as a CTM file holds them (times rounded to ``decimals``, the recipe's stages
    pass CTMs between them as files): what the next stage reads back."""
    return parse_ctm_lines(format_ctm_lines(utt, segments, decimals)).get(utt, [])


def format_ctm_lines(utt: str, segments: Iterable[Segment], decimals: int = 2) -> list[str]:
    lines = []
    for seg in segments:
        start = round(seg.start, decimals)
        dur = round(seg.end, decimals) - start
        lines.append(f"{utt} 1 {start:.{decimals}f} {dur:.{decimals}f} {seg.symbol}\n")
    return lines


def write_ctm(path: str | os.PathLike, ctm: dict[str, list[Segment]], decimals: int = 2) -> None:
    """Write a CTM atomically, utterances in C order, segments in time order."""
    with atomic_write(path) as f:
        for utt in sorted(ctm, key=lambda u: u.encode("utf-8")):
            f.writelines(format_ctm_lines(utt, sorted(ctm[utt], key=lambda s: s.start), decimals))

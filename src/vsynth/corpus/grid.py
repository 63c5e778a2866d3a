"""The GRID audio-visual corpus: sentence ids, word alignments, and the train/dev/test split.

GRID sentences follow ``command colour preposition letter digit adverb`` and the file id spells
the sentence one character per word: ``bbaf2n`` = "bin blue at f two now" (``z`` is zero).
Alignment files hold ``start end word`` lines in units of 1/25000 s.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

from vsynth.data.ctm import Segment

ALIGN_UNITS_PER_SECOND = 25000.0
COMMANDS = {"b": "bin", "l": "lay", "p": "place", "s": "set"}
COLOURS = {"b": "blue", "g": "green", "r": "red", "w": "white"}
PREPOSITIONS = {"a": "at", "b": "by", "i": "in", "w": "with"}
DIGITS = {
    "z": "zero",
    "1": "one",
    "2": "two",
    "3": "three",
    "4": "four",
    "5": "five",
    "6": "six",
    "7": "seven",
    "8": "eight",
    "9": "nine",
}
ADVERBS = {"a": "again", "n": "now", "p": "please", "s": "soon"}
NON_WORDS = ("sil", "sp")


class GridError(ValueError):
    """A GRID file that does not fit the corpus' conventions; the message names it."""


def words_from_id(sentence_id: str) -> list[str]:
    """Spell out a GRID sentence id (``bbaf2n`` -> bin blue at f two now)."""
    if len(sentence_id) != 6:
        raise GridError(f"'{sentence_id}' is not a GRID sentence id (6 characters expected)")
    c, col, prep, letter, digit, adv = sentence_id
    try:
        if not ("a" <= letter <= "z") or letter == "w":
            raise KeyError(letter)
        return [COMMANDS[c], COLOURS[col], PREPOSITIONS[prep], letter, DIGITS[digit], ADVERBS[adv]]
    except KeyError:
        raise GridError(f"'{sentence_id}' is not a GRID sentence id (bad character)") from None


def read_align(path: str | os.PathLike) -> list[Segment]:
    """Read a GRID ``.align`` file into segments in seconds (sil/sp kept)."""
    segments = []
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            parts = line.split()
            if not parts:
                continue
            if len(parts) != 3:
                raise GridError(f"{path}:{lineno}: expected 'start end word', got '{line.strip()}'")
            try:
                start, end = int(parts[0]), int(parts[1])
            except ValueError:
                raise GridError(f"{path}:{lineno}: start/end are not integers") from None
            if end <= start:
                raise GridError(f"{path}:{lineno}: segment '{parts[2]}' ends before it starts")
            if segments and start * 1.0 / ALIGN_UNITS_PER_SECOND < segments[-1].end - 1e-9:
                raise GridError(f"{path}:{lineno}: segment '{parts[2]}' overlaps the previous one")
            segments.append(Segment(start / ALIGN_UNITS_PER_SECOND, end / ALIGN_UNITS_PER_SECOND, parts[2].lower()))
    if not segments:
        raise GridError(f"{path}: empty alignment file")
    return segments


def check_align_words(sentence_id: str, segments: list[Segment], path: str | os.PathLike) -> list[str]:
    """Return the words of an alignment, raising if they disagree with the sentence id."""
    words = [s.symbol for s in segments if s.symbol not in NON_WORDS]
    expected = words_from_id(sentence_id)
    if words != expected:
        raise GridError(
            f"{path}: words '{' '.join(words)}' disagree with the id {sentence_id} ('{' '.join(expected)}')"
        )
    return words


def split_ids(utt_ids: list[str], test_ids: list[str], dev_fraction: float, seed: int) -> dict[str, list[str]]:
    """Deterministic train/dev/test split: ``test`` from the fixed list, ``dev`` a seeded sample
    of ``dev_fraction`` of the rest, ``train`` what remains."""
    test = sorted(set(test_ids) & set(utt_ids))
    rest = sorted(set(utt_ids) - set(test))
    num_dev = round(dev_fraction * len(rest))
    dev = sorted(random.Random(seed).sample(rest, num_dev))
    train = sorted(set(rest) - set(dev))
    return {"train": train, "dev": dev, "test": test}


def find_videos(root: str | os.PathLike) -> dict[str, Path]:
    """Map sentence id to video path, for ``<root>/video/<id>.{mp4,mpg,mov,avi}``."""
    root = Path(root)
    videos: dict[str, Path] = {}
    for path in sorted((root / "video").iterdir()):
        if path.suffix.lower() in (".mp4", ".mpg", ".mpeg", ".mov", ".avi") and not path.name.startswith("."):
            if path.stem in videos:
                raise GridError(f"{root}/video: two videos for id {path.stem}: {videos[path.stem]} and {path}")
            videos[path.stem] = path
    return videos

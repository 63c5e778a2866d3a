"""The text front end: sentences -> words, pronunciations and phrase breaks, as an untimed phone
sequence that stage 6 can label and the duration model (stage 10) can time.

Pronunciations come from CMUdict, the first listed where a word has several (the same every time);
words it lacks go to the letter-to-sound model (:mod:`vsynth.text.g2p`), loaded only when needed.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from vsynth.data.ctm import Segment
from vsynth.phones import SHORT_PAUSE, SILENCE, normalise_phone
from vsynth.text.lexicon import cmudict
from vsynth.text.normalise import MAJOR, Sentence, TextError, normalise
from vsynth.utils.fileio import atomic_write

UTT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
PHONE_SPAN = 0.1  # placeholder duration of each phone in the untimed CTM, s (>= the phrase threshold)


class Lexicon:
    """CMUdict first, then the letter-to-sound model. ``lookup`` returns (stressed phones, source)."""

    def __init__(self, g2p_path: str | os.PathLike | None):
        self._dict = cmudict()
        self._g2p_path = g2p_path
        self._g2p = None

    def known(self, word: str) -> bool:
        return word in self._dict

    def lookup(self, word: str, where: str) -> tuple[list[str], str]:
        prons = self._dict.get(word)
        if prons:
            return list(prons[0]), "cmudict"
        if self._g2p is None:
            if not self._g2p_path or not os.path.isfile(self._g2p_path):
                raise TextError(
                    f"{where}: '{word}' is not in CMUdict and there is no letter-to-sound model "
                    f"({self._g2p_path or 'none given'}; stage 10 trains exp/g2p/g2p.npz)"
                )
            from vsynth.text.g2p import load_g2p

            self._g2p = load_g2p(self._g2p_path)
        try:
            return self._g2p.pronounce(word), "g2p"
        except ValueError as e:
            raise TextError(f"{where}: {e}") from e


class SentenceFileError(TextError):
    """The bad lines of a sentence file, every one of them: ``problems`` holds one message a line,
    each naming the file, the line and the sentence's id."""

    def __init__(self, problems: list[str]):
        super().__init__("\n".join(problems))
        self.problems = problems


def safe_prefix(prefix: str) -> str:
    """An id prefix made of the characters utterance ids may hold (a file name with spaces in it)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", prefix).lstrip("_.-") or "s"


def read_sentence_lines(
    path: str | os.PathLike, with_ids: bool, prefix: str
) -> tuple[list[tuple[str, str, str]], list[str]]:
    """(utterance id, text, where) of each good line that holds a sentence, ``where`` its
    ``<file>:<line>``, and a message for each bad line. With ``with_ids`` each line is ``<id>
    <sentence>``; otherwise the id is ``<prefix>-<line number, 4 digits>`` (:func:`safe_prefix`), so
    that an id names its line. Blank lines are skipped. Every bad line (a bad or repeated id, an id
    with no sentence) is found in one pass, each message naming the file, the line and the id."""
    out, seen, problems = [], {}, []
    prefix = safe_prefix(prefix)
    with open(path, encoding="utf-8") as f:
        try:
            lines = f.read().splitlines()
        except UnicodeDecodeError as e:
            return [], [f"{path}: not UTF-8 text ({e})"]
    for n, line in enumerate(lines, 1):
        where = f"{path}:{n}"
        if not line.strip():
            continue
        if with_ids:
            parts = line.strip().split(maxsplit=1)
            utt, text = parts[0], parts[1] if len(parts) > 1 else ""
            if not UTT_ID.fullmatch(utt):
                problems.append(f"{where}: bad utterance id '{utt}' (letters, digits, '_', '-', '.')")
                continue
        else:
            utt, text = f"{prefix}-{n:04d}", line
        if not text.strip():
            problems.append(f"{where}: sentence {utt} is empty")
        elif utt in seen:
            problems.append(f"{where}: sentence {utt}: utterance id {utt} given twice (first on line {seen[utt]})")
        else:
            seen[utt] = n
            out.append((utt, text, where))
    if not out and not problems:
        problems.append(f"{path}: no sentences")
    return out, problems


def read_sentences(path: str | os.PathLike, with_ids: bool, prefix: str) -> list[tuple[str, str, str]]:
    """:func:`read_sentence_lines`' sentences; raises :class:`SentenceFileError` with every bad line."""
    rows, problems = read_sentence_lines(path, with_ids, prefix)
    if problems:
        raise SentenceFileError(problems)
    return rows


@dataclass
class Frontend:
    lexicon: Lexicon
    pause_minor: float = 0.15  # the shortest pause at a minor break (, ; :), s
    pause_major: float = 0.3  # ... at a major one (. ! ? inside the line)

    def sentence(self, utt: str, text: str) -> Sentence:
        return normalise(utt, text, self.lexicon.known)

    def untimed(self, sent: Sentence) -> tuple[list[Segment], list[Segment], dict[str, tuple[list[str], str]]]:
        """The phone and word CTM of ``sent`` with placeholder times: every phone PHONE_SPAN long, a
        pause as long as its break's shortest pause (the floor the duration model keeps to), and
        the pronunciations used."""
        where = f"sentence {sent.utt}"
        phones, words, prons = [], [], {}
        t = 0.0

        def add(symbol, dur):
            nonlocal t
            phones.append(Segment(round(t, 3), round(t + dur, 3), symbol))
            t += dur

        add(SILENCE, PHONE_SPAN)
        for i, w in enumerate(sent.words):
            pron, source = self.lexicon.lookup(w, where)
            if not pron:
                raise TextError(f"{where}: no pronunciation for '{w}'")
            prons[w] = (pron, source)
            start = t
            for p in pron:
                add(normalise_phone(p), PHONE_SPAN)
            words.append(Segment(round(start, 3), round(t, 3), w))
            if i in sent.breaks:
                add(SHORT_PAUSE, self.pause_major if sent.breaks[i] == MAJOR else self.pause_minor)
        add(SILENCE, PHONE_SPAN)
        return phones, words, prons


def write_lexicon(path: str | os.PathLike, prons: dict[str, tuple[list[str], str]]) -> None:
    """A Kaldi-style lexicon.txt: ``<word> <phone> ...`` (stressed ARPAbet), sorted."""

    with atomic_write(path) as f:
        f.writelines(f"{w} {' '.join(p)}\n" for w, (p, _) in sorted(prons.items()))


def read_lexicon(path: str | os.PathLike) -> dict[str, list[str]]:
    """A data dir's lexicon.txt, one pronunciation a word (the front end's choice)."""
    out: dict[str, list[str]] = {}
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            parts = line.split()
            if len(parts) < 2:
                raise ValueError(f"{path}:{n}: expected '<word> <phone> ...'")
            out[parts[0]] = parts[1:]
    return out

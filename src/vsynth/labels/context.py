"""The linguistic layer of an utterance and its HTS-style full-context labels.

From the phone CTM (41-symbol set), a word CTM, the transcript and the DV CTM, an utterance is
organised as phrases > words > syllables > phones, with its DV segments beside the phones (the
:class:`Structure`). Syllables come from the maximum-onset syllabifier, lexical stress from CMUdict
(the pronunciation whose phones match the aligned ones). Phrases are split at every silence and at
pauses (sp) of at least ``pause_threshold`` seconds.

Stage 6 writes a structure as two label tiers, and every later stage reads them back with
:func:`parse_labels`: the labels are the one description of an utterance's inputs, so an edited
label file changes every stage that follows.

Phone tier (one line per phone segment, times in HTK units of 100 ns)::

    start end LL^L-C+R=RR@pf_pb/A:DLL^DL-DC+DR=DRR@dn/B:stress-np@sf-sb&spf-spb/C:ns@wf-wb/D:ps-pw@pf-pb/E:us-uw-up

LL..RR: the phone and its two neighbours each side; pf/pb: position of the phone in its syllable
(forward, backward); A: the DV at the phone's centre and its neighbours, dn: the number of phones
overlapping that DV; B: syllable stress, phones in the syllable, syllable position in word and in
phrase; C: syllables in the word, word position in phrase; D: syllables and words in the phrase,
phrase position in the utterance; E: syllables, words and phrases in the utterance. Fields that
do not apply (silences) are ``x``.

DV tier (one line per DV segment, same time units)::

    start end DLL^DL-DC+DR=DRR@dn

the DV, its two neighbours each side and the number of phones it overlaps.
"""

from __future__ import annotations

import bisect
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from vsynth.data.ctm import Segment, overlapping
from vsynth.labels.syllabify import syllabify
from vsynth.phones import SHORT_PAUSE, SILENCE, VOWELS
from vsynth.text.lexicon import cmudict
from vsynth.utils.fileio import read_dict

NON_SPEECH = (SILENCE, SHORT_PAUSE)


class LabelError(ValueError):
    """An utterance whose alignments do not fit together; the message names it."""


@dataclass
class Syllable:
    phones: list[int]  # indices into Utterance.phones
    stress: int


@dataclass
class Word:
    text: str
    syllables: list[Syllable]
    phrase: int = 0

    @property
    def phones(self) -> list[int]:
        return [p for s in self.syllables for p in s.phones]


@dataclass
class Structure:
    utt: str
    phones: list[Segment]
    words: list[Word]
    num_phrases: int
    phone_word: list[int | None] = field(default_factory=list)  # word of each phone (None: silence)
    phone_syllable: list[tuple[int, int] | None] = field(default_factory=list)  # (word, syllable)
    phone_phrase: list[int | None] = field(default_factory=list)
    dvs: list[Segment] | None = None  # the DV segments, where the utterance has them

    def syllables_in_phrase(self, phrase: int) -> list[tuple[int, int]]:
        return [
            (w, s) for w, word in enumerate(self.words) if word.phrase == phrase for s in range(len(word.syllables))
        ]

    def words_in_phrase(self, phrase: int) -> list[int]:
        return [w for w, word in enumerate(self.words) if word.phrase == phrase]

    @property
    def num_syllables(self) -> int:
        return sum(len(w.syllables) for w in self.words)

    def phones_in_dv(self, k: int) -> list[int]:
        """Phones that DV ``k`` overlaps."""
        return overlapping(self.phones, self.dvs[k].start, self.dvs[k].end)

    def dvs_in_syllable(self, w: int, s: int) -> list[int]:
        """DVs that overlap syllable ``s`` of word ``w``."""
        syl = self.words[w].syllables[s]
        return overlapping(self.dvs, self.phones[syl.phones[0]].start, self.phones[syl.phones[-1]].end)


class StressLexicon:
    """Lexical stress from CMUdict, or first from ``extra`` (word -> stressed phones: a data dir's
    lexicon.txt, the front end's pronunciations, letter-to-sound ones included)."""

    def __init__(self, extra: dict[str, list[str]] | None = None):
        self._dict = cmudict()
        self._extra = {word: [pron] + [p for p in self._dict.get(word, []) if p != pron]
                       for word, pron in (extra or {}).items()}

    def stress(self, word: str, phones: list[str]) -> list[int]:
        """Stress (0, 1, 2) of each vowel of the aligned pronunciation."""
        vowels = sum(p in VOWELS for p in phones)
        w = word.lower()
        prons = self._extra[w] if w in self._extra else self._dict.get(w, [])
        for pron in prons:
            if [p.rstrip("012").lower() for p in pron] == phones:
                return [int(p[-1]) for p in pron if p[-1].isdigit()]
        for pron in prons:
            marks = [int(p[-1]) for p in pron if p[-1].isdigit()]
            if len(marks) == vowels:
                return marks
        return [1 if i == 0 else 0 for i in range(vowels)]


def build_structure(
    utt: str,
    phones: list[Segment],
    words: list[Segment],
    text: list[str],
    lexicon: StressLexicon,
    pause_threshold: float = 0.1,
    dvs: list[Segment] | None = None,
) -> Structure:
    spoken = [w for w in words if w.symbol not in NON_SPEECH]
    if [w.symbol for w in spoken] != [t.lower() for t in text]:
        raise LabelError(
            f"utterance {utt}: word alignment '{' '.join(w.symbol for w in spoken)}' does not match "
            f"the transcript '{' '.join(text)}'"
        )
    def distance(i: int, mid: float) -> float:
        w = spoken[i]
        return 0.0 if w.start <= mid < w.end else min(abs(mid - w.start), abs(mid - w.end))

    # Each phone goes to the word its centre falls in, else the nearest (the first of equals). Words
    # in time order, none overlapping (an aligner's): only the words either side of the centre can be
    # nearest, found by bisection; otherwise every word is looked at.
    ordered = all(a.end <= b.start + 1e-9 and a.start <= a.end for a, b in zip(spoken, spoken[1:]))
    starts = [w.start for w in spoken]
    phone_word: list[int | None] = []
    for p in phones:
        if p.symbol in NON_SPEECH:
            phone_word.append(None)
            continue
        mid = (p.start + p.end) / 2
        if ordered and spoken:
            j = bisect.bisect_right(starts, mid) - 1
            candidates = range(max(0, j - 1), min(len(spoken), j + 3))
        else:
            candidates = range(len(spoken))
        phone_word.append(min(candidates, key=lambda i: distance(i, mid)))
    # Words keep the order of their phones; a word that got no phone is an alignment error.
    word_phones: list[list[int]] = [[] for _ in spoken]
    for i, w in enumerate(phone_word):
        if w is not None:
            word_phones[w].append(i)
    for w, idx in enumerate(word_phones):
        if not idx:
            raise LabelError(
                f"utterance {utt}: no phone falls in word '{spoken[w].symbol}' "
                f"({spoken[w].start:.2f}-{spoken[w].end:.2f}s)"
            )
        if idx != list(range(idx[0], idx[-1] + 1)) or any(phones[i].symbol in NON_SPEECH for i in idx):
            raise LabelError(f"utterance {utt}: the phones of word '{spoken[w].symbol}' are not contiguous")
    word_objs = []
    for w, idx in enumerate(word_phones):
        symbols = [phones[i].symbol for i in idx]
        stress = lexicon.stress(spoken[w].symbol, symbols)
        syls = []
        vowel_no = 0
        for s in syllabify(symbols):
            has_vowel = any(symbols[j] in VOWELS for j in s)
            syls.append(Syllable([idx[j] for j in s], stress[vowel_no] if has_vowel and vowel_no < len(stress) else 0))
            vowel_no += has_vowel
        word_objs.append(Word(spoken[w].symbol, syls))
    # Phrases: a new one after every silence, and after pauses of at least the threshold.
    phrase = 0
    last_word = None
    for i, p in enumerate(phones):
        w = phone_word[i]
        if w is None:
            if last_word is not None and (p.symbol == SILENCE or p.end - p.start >= pause_threshold - 1e-9):
                if any(phone_word[j] is not None for j in range(i + 1, len(phones))):
                    phrase += 1
                    last_word = None
            continue
        if w != last_word:
            word_objs[w].phrase = phrase
            last_word = w
    num_phrases = phrase + 1
    phone_syllable: list[tuple[int, int] | None] = [None] * len(phones)
    for w, word in enumerate(word_objs):
        for s, syl in enumerate(word.syllables):
            for i in syl.phones:
                phone_syllable[i] = (w, s)
    phone_phrase = [word_objs[w].phrase if w is not None else None for w in phone_word]
    return Structure(utt, phones, word_objs, num_phrases, phone_word, phone_syllable, phone_phrase, dvs or None)


def _dv_at(dvs: list[Segment], p: Segment) -> int:
    """The DV at the centre of phone ``p``, decided on the labels' integer time grid (HTK units), so
    that labels read back from a file name the DV they were written with: a centre that falls on a
    DV boundary belongs to the later DV."""
    t2 = _htk(p.start) + _htk(p.end)  # twice the centre
    for i, d in enumerate(dvs):
        if 2 * _htk(d.start) <= t2 < 2 * _htk(d.end):
            return i
    return len(dvs) - 1 if t2 >= 2 * _htk(dvs[-1].end) else 0


def _quin(seq: list[str], i: int) -> str:
    def at(j):
        return seq[j] if 0 <= j < len(seq) else "x"

    return f"{at(i - 2)}^{at(i - 1)}-{seq[i]}+{at(i + 1)}={at(i + 2)}"


def _htk(t: float) -> int:
    return int(round(t * 1e7))


def full_context_labels(st: Structure) -> list[str]:
    """HTS-style label lines of every phone segment (format in the module docstring)."""
    ph = [p.symbol for p in st.phones]
    syl_count = st.num_syllables
    lines = []
    in_phrase: dict[int, tuple[list, list]] = {}
    for i, p in enumerate(st.phones):
        quin = _quin(ph, i)
        if st.dvs:
            k = _dv_at(st.dvs, p)
            dv = f"{_quin([d.symbol for d in st.dvs], k)}@{len(st.phones_in_dv(k))}"
        else:
            dv = "x^x-x+x=x@x"
        loc = st.phone_syllable[i]
        if loc is None:
            pos = "x_x"
            b = "x-x@x-x&x-x"
            c = "x@x-x"
            dfield = "x-x@x-x"
        else:
            w, s = loc
            word = st.words[w]
            syl = word.syllables[s]
            j = syl.phones.index(i)
            pos = f"{j + 1}_{len(syl.phones) - j}"
            if word.phrase not in in_phrase:  # once per phrase
                in_phrase[word.phrase] = (st.syllables_in_phrase(word.phrase), st.words_in_phrase(word.phrase))
            sylls, words = in_phrase[word.phrase]
            sp = sylls.index((w, s))
            b = f"{syl.stress}-{len(syl.phones)}@{s + 1}-{len(word.syllables) - s}&{sp + 1}-{len(sylls) - sp}"
            wp = words.index(w)
            c = f"{len(word.syllables)}@{wp + 1}-{len(words) - wp}"
            dfield = f"{len(sylls)}-{len(words)}@{word.phrase + 1}-{st.num_phrases - word.phrase}"
        e = f"{syl_count}-{len(st.words)}-{st.num_phrases}"
        lines.append(f"{_htk(p.start)} {_htk(p.end)} {quin}@{pos}/A:{dv}/B:{b}/C:{c}/D:{dfield}/E:{e}")
    return lines


def dv_labels(st: Structure) -> list[str]:
    """Label lines of the DV tier (format in the module docstring); empty without DVs."""
    names = [d.symbol for d in st.dvs or []]
    return [
        f"{_htk(d.start)} {_htk(d.end)} {_quin(names, k)}@{len(st.phones_in_dv(k))}" for k, d in enumerate(st.dvs or [])
    ]


_N = r"(?:\d+|x)"  # a count or position, or x where it does not apply
_PHONE_LINE = re.compile(  # the fields parse_labels rebuilds from; the others are checked by rewriting
    rf"^(?P<start>\d+) (?P<end>\d+) [^\s^]+\^[^\s-]+-(?P<ph>[^\s+]+)\+[^\s=]+=[^\s@]+@{_N}_{_N}/A:\S*"
    rf"/B:(?P<stress>{_N})-{_N}@(?P<sw>{_N})-{_N}&{_N}-{_N}/C:{_N}@(?P<wp>{_N})-{_N}"
    rf"/D:{_N}-{_N}@(?P<phrase>{_N})-{_N}/E:{_N}-{_N}-(?P<uphr>{_N})$"
)
_DV_LINE = re.compile(r"^(?P<start>\d+) (?P<end>\d+) [^\s^]+\^[^\s-]+-(?P<dv>[^\s+]+)\+[^\s=]+=[^\s@]+@\d+$")


def read_label_scps(label_dir: str | os.PathLike) -> dict[str, tuple[str, str | None]]:
    """``{utt: (phone label path, DV label path or None)}`` of a stage-6 label dir."""

    d = Path(label_dir)
    if not (d / "labels.scp").is_file():
        raise FileNotFoundError(f"{d / 'labels.scp'}: no labels (stage 6 writes them)")
    dv = read_dict(d / "dv_labels.scp") if (d / "dv_labels.scp").is_file() else {}
    return {u: (p, dv.get(u)) for u, p in read_dict(d / "labels.scp").items()}


def load_labels(utt: str, phone_path: str, dv_path: str | None = None) -> Structure:
    """:func:`parse_labels` of an utterance's label files."""
    phone_lines = Path(phone_path).read_text(encoding="utf-8").splitlines()
    dv_lines = Path(dv_path).read_text(encoding="utf-8").splitlines() if dv_path else None
    return parse_labels(utt, phone_lines, dv_lines, phone_path, dv_path or "")


def _times(m: re.Match) -> tuple[float, float]:
    return int(m["start"]) / 1e7, int(m["end"]) / 1e7


def parse_labels(
    utt: str,
    phone_lines: list[str],
    dv_lines: list[str] | None = None,
    where: str | os.PathLike = "",
    dv_where: str | os.PathLike = "",
) -> Structure:
    """The :class:`Structure` that :func:`full_context_labels` and :func:`dv_labels` wrote.

    Syllables, words and phrases are rebuilt from the position fields (a new syllable where the
    syllable, word or phrase position changes); then every line must be the one the rebuilt
    structure writes, so a count or context that disagrees is caught. Blank lines are ignored. A
    line that does not parse or does not agree raises :class:`LabelError` naming the file
    (``where``, ``dv_where``), the line and the utterance. Word spellings are not part of the
    labels (``Word.text`` is empty).
    """
    files = {"phone": where or "phone labels", "DV": dv_where or "DV labels"}

    def fail(lineno: int, why: str, tier: str = "phone"):
        raise LabelError(f"{files[tier]}:{lineno}: utterance {utt}: {why}")

    phones: list[Segment] = []
    words: list[Word] = []
    phone_syllable: list[tuple[int, int] | None] = []
    last_key = None
    num_phrases = 1
    phone_lines = [(n, line.strip()) for n, line in enumerate(phone_lines, 1) if line.strip()]
    dv_lines = [(n, line.strip()) for n, line in enumerate(dv_lines or [], 1) if line.strip()]
    for lineno, line in phone_lines:
        m = _PHONE_LINE.match(line)
        if not m:
            fail(lineno, f"not a full-context label: '{line}'")
        start, end = _times(m)
        if end <= start or (phones and start < phones[-1].end - 1e-9):
            fail(lineno, "segment times are not increasing")
        phones.append(Segment(start, end, m["ph"]))
        if m["uphr"] != "x":
            num_phrases = int(m["uphr"])
        if m["stress"] == "x":
            phone_syllable.append(None)
            continue
        try:
            key = (int(m["phrase"]) - 1, int(m["wp"]), int(m["sw"]) - 1)
            stress = int(m["stress"])
        except ValueError:
            fail(lineno, "a speech phone with 'x' in its syllable, word or phrase fields")
        if last_key is None or key[:2] != last_key[:2]:
            words.append(Word("", [], key[0]))
        if key != last_key:
            words[-1].syllables.append(Syllable([], stress))
        last_key = key
        words[-1].syllables[-1].phones.append(len(phones) - 1)
        phone_syllable.append((len(words) - 1, len(words[-1].syllables) - 1))
    if not phones:
        fail(0, "no label lines")
    phone_word = [loc[0] if loc else None for loc in phone_syllable]
    phone_phrase = [words[w].phrase if w is not None else None for w in phone_word]
    dvs = []
    for lineno, line in dv_lines:
        m = _DV_LINE.match(line)
        if not m:
            fail(lineno, f"not a DV label: '{line}'", "DV")
        start, end = _times(m)
        if end <= start or (dvs and start < dvs[-1].end - 1e-9):
            fail(lineno, "DV segment times are not increasing", "DV")
        dvs.append(Segment(start, end, m["dv"]))
    st = Structure(utt, phones, words, num_phrases, phone_word, phone_syllable, phone_phrase, dvs or None)
    # Every count and position the lines state must be the one the rebuilt structure implies.
    for tier, given, implied in (
        ("phone", phone_lines, full_context_labels(st)),
        ("DV", dv_lines, dv_labels(st)),
    ):
        for (lineno, a), b in zip(given, implied):
            if a != b:
                fail(
                    lineno,
                    f"the {tier} label '{a}' disagrees with the utterance its labels describe (expected '{b}')",
                    tier,
                )
    return st

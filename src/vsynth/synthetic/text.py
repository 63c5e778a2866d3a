"""Sentences, pronunciations and phone durations of the synthetic corpus.

Sentences come from a small grammar whose slots are filled with CMUdict words; the word lists
cover all 39 CMUdict phones, and the first sentences prefer words with phones not yet used so that
even a corpus of a handful of utterances holds every phone. Durations come from per-phone means
with stress and phrase-final lengthening and log-normal jitter, quantised to 10 ms.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from vsynth.data.ctm import Segment
from vsynth.phones import CMUDICT_PHONES, SHORT_PAUSE, SILENCE, VOWELS, normalise_phone
from vsynth.text.lexicon import cmudict

FRAMES_PER_SECOND = 100  # timings are quantised to 10 ms frames

DEFAULT_SLOTS: dict[str, list[str]] = {
    "det": ["the", "a", "this", "that", "each"],
    "adj": [
        "big",
        "small",
        "young",
        "cheap",
        "good",
        "huge",
        "rough",
        "thick",
        "loyal",
        "pleasant",
        "joyful",
        "red",
        "quiet",
        "old",
    ],
    "noun": [
        "boy",
        "girl",
        "house",
        "book",
        "fish",
        "vision",
        "measure",
        "king",
        "shoe",
        "voice",
        "mouth",
        "thing",
        "bird",
        "father",
        "water",
        "judge",
        "cow",
        "garage",
        "treasure",
        "wolf",
    ],
    "verb": [
        "saw",
        "found",
        "wants",
        "moved",
        "took",
        "pushed",
        "showed",
        "brought",
        "heard",
        "liked",
        "chose",
        "played",
        "washed",
        "kept",
    ],
    "prep": ["with", "near", "behind", "under", "beside"],
    "adv": ["today", "again", "quickly", "now", "usually", "there", "yesterday"],
}
# A pause ("|") splits the sentence into two phrases.
DEFAULT_TEMPLATES: list[list[str]] = [
    ["det", "adj", "noun", "verb", "det", "noun", "adv"],
    ["det", "noun", "verb", "det", "adj", "noun", "|", "adv"],
    ["det", "adj", "noun", "verb", "prep", "det", "noun"],
    ["det", "noun", "verb", "det", "noun", "|", "prep", "det", "adj", "noun"],
]

# Mean durations in seconds by phone class.
_DIPHTHONGS = {"aw", "ay", "ey", "ow", "oy"}
_STOPS = {"p", "b", "t", "d", "k", "g"}
_AFFRICATES = {"ch", "jh"}
_FRICATIVES = {"f", "v", "th", "dh", "s", "z", "sh", "zh", "hh"}
_NASALS = {"m", "n", "ng"}


def mean_duration(phone: str) -> float:
    if phone in _DIPHTHONGS:
        return 0.14
    if phone in VOWELS:
        return 0.11
    if phone in _STOPS:
        return 0.07
    if phone in _AFFRICATES:
        return 0.09
    if phone in _FRICATIVES:
        return 0.085
    if phone in _NASALS:
        return 0.07
    return 0.06  # approximants l r w y


class SyntheticConfigError(ValueError):
    """A configuration the generator cannot use; the message says which setting."""


@dataclass
class Word:
    word: str
    phones: list[str]  # 41-symbol set
    stress: list[int]  # per phone: CMUdict stress of vowels, -1 for consonants


@dataclass
class Utterance:
    utt: str
    words: list[Word]
    pause_after: list[bool]  # per word: a pause follows it
    phones: list[Segment] = field(default_factory=list)
    word_segments: list[Segment] = field(default_factory=list)

    @property
    def text(self) -> str:
        return " ".join(w.word for w in self.words)

    @property
    def duration(self) -> float:
        return self.phones[-1].end


class Lexicon:
    """Pronunciations from CMUdict (first variant)."""

    def __init__(self):
        self._dict = cmudict()

    def lookup(self, word: str) -> Word:
        prons = self._dict.get(word.lower())
        if not prons:
            raise SyntheticConfigError(f"word '{word}' is not in the CMUdict dictionary")
        phones, stress = [], []
        for symbol in prons[0]:
            phones.append(normalise_phone(symbol))
            stress.append(int(symbol[-1]) if symbol[-1].isdigit() else -1)
        return Word(word.lower(), phones, stress)


def make_sentences(
    num_utts: int,
    seed: int,
    lexicon: Lexicon,
    slots: dict[str, list[str]] | None = None,
    templates: list[list[str]] | None = None,
    pause_probability: float = 0.3,
    utt_prefix: str = "synth-u",
) -> list[Utterance]:
    """Draw ``num_utts`` sentences; words with phones not yet covered are preferred."""
    if num_utts < 1:
        raise SyntheticConfigError(f"num_utts must be at least 1, got {num_utts}")
    slots = slots or DEFAULT_SLOTS
    templates = templates or DEFAULT_TEMPLATES
    for t in templates:
        for slot in t:
            if slot != "|" and slot not in slots:
                raise SyntheticConfigError(f"template {' '.join(t)} uses slot '{slot}' that has no word list")
    words = {slot: [lexicon.lookup(w) for w in ws] for slot, ws in slots.items()}
    for slot, ws in words.items():
        if not ws:
            raise SyntheticConfigError(f"slot '{slot}' has an empty word list")
    rng = random.Random(seed)
    uncovered = set(CMUDICT_PHONES)
    out = []
    for i in range(num_utts):
        template = templates[rng.randrange(len(templates))]
        chosen: list[Word] = []
        pauses: list[bool] = []
        for slot in template:
            if slot == "|":
                if chosen and rng.random() < pause_probability:
                    pauses[-1] = True
                continue
            candidates = words[slot]
            useful = [w for w in candidates if uncovered & set(w.phones)]
            w = rng.choice(useful or candidates)
            uncovered -= set(w.phones)
            chosen.append(w)
            pauses.append(False)
        out.append(Utterance(f"{utt_prefix}{i + 1:04d}", chosen, pauses))
    return out


def assign_durations(
    utt: Utterance,
    rng: random.Random,
    jitter: float = 0.2,
    phrase_final_lengthening: float = 1.4,
    stress_lengthening: float = 1.25,
    edge_silence: tuple[float, float] = (0.3, 0.6),
    pause: tuple[float, float] = (0.15, 0.35),
    min_duration: float = 0.03,
) -> None:
    """Fill ``utt.phones`` and ``utt.word_segments`` with times quantised to 10 ms frames."""
    frames: list[tuple[str, int]] = []
    word_spans: list[tuple[str, int, int]] = []

    def to_frames(seconds: float) -> int:
        return max(int(round(seconds * FRAMES_PER_SECOND)), int(round(min_duration * FRAMES_PER_SECOND)))

    frames.append((SILENCE, to_frames(rng.uniform(*edge_silence))))
    for wi, word in enumerate(utt.words):
        phrase_final = utt.pause_after[wi] or wi == len(utt.words) - 1
        start = sum(n for _, n in frames)
        for phone, stress in zip(word.phones, word.stress):
            d = mean_duration(phone)
            if stress == 1:
                d *= stress_lengthening
            elif stress == 0:
                d *= 0.8
            if phrase_final:
                d *= phrase_final_lengthening
            d *= rng.lognormvariate(0.0, jitter)
            frames.append((phone, to_frames(d)))
        word_spans.append((word.word, start, sum(n for _, n in frames)))
        if utt.pause_after[wi] and wi < len(utt.words) - 1:
            frames.append((SHORT_PAUSE, to_frames(rng.uniform(*pause))))
    frames.append((SILENCE, to_frames(rng.uniform(*edge_silence))))
    t = 0
    utt.phones = []
    for phone, n in frames:
        utt.phones.append(Segment(t / FRAMES_PER_SECOND, (t + n) / FRAMES_PER_SECOND, phone))
        t += n
    utt.word_segments = []
    prev_end = 0
    for word, s, e in word_spans:
        if s > prev_end:
            utt.word_segments.append(
                Segment(prev_end / FRAMES_PER_SECOND, s / FRAMES_PER_SECOND, SILENCE if prev_end == 0 else SHORT_PAUSE)
            )
        utt.word_segments.append(Segment(s / FRAMES_PER_SECOND, e / FRAMES_PER_SECOND, word))
        prev_end = e
    utt.word_segments.append(Segment(prev_end / FRAMES_PER_SECOND, t / FRAMES_PER_SECOND, SILENCE))

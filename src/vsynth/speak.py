"""Speech for typed text: eSpeak NG (Debian's ``espeak-ng``, offline) through its C library, with
the synthesizer's own phoneme and word events, so that the animation can be timed to the audio
exactly as eSpeak made it.

eSpeak NG's library (``libespeak-ng.so.1``, speak_lib.h) is driven through ctypes in synchronous
mode: ``espeak_Synth`` calls back with the audio (16-bit, 22,050 Hz) and a list of events, each with
the sample at which it falls: a WORD event where a word of the text starts (its character
position), a PHONEME event where each phoneme starts (its IPA name, with
``espeakINITIALIZE_PHONEME_IPA``; an empty name is a pause), END at the end. Each phoneme lasts to
the next event. The IPA names are mapped to vsynth's ARPAbet phones (:data:`IPA_ARPABET`; a
diphthong with its r, ``ɑːɹ``, becomes two phones that share its time evenly).

The text eSpeak reads is the front end's normalisation of the sentence (its words, the phrase
breaks as commas and full stops), so that the voice and the mouth say the same words; each of
eSpeak's words is matched to the front end's by its position in that text.

Each synthesis runs in a process of its own (vsynth/espeak_worker.py, the standard library only):
the library keeps state from one synthesis to the next, which would make the same sentence come out
differently the second time. ``VSYNTH_ESPEAK_LIBRARY`` names another library file (tests point it
at a missing one).
"""

from __future__ import annotations

import ctypes.util
import json
import os
import struct
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vsynth.data.ctm import Segment

PACKAGE = "espeak-ng"  # Debian's package of the program and its library
SAMPLE_RATE = 22050
# eSpeak NG's English phonemes (en-us, en-gb; their IPA names in events) -> ARPAbet (conf/phones.txt).
IPA_ARPABET: dict[str, tuple[str, ...]] = {
    "p": ("p",), "b": ("b",), "t": ("t",), "d": ("d",), "k": ("k",), "ɡ": ("g",), "g": ("g",), "ʔ": ("t",),
    "ɾ": ("t",), "x": ("k",), "m": ("m",), "n": ("n",), "ŋ": ("ng",), "n̩": ("ah", "n"), "f": ("f",), "v": ("v",),
    "θ": ("th",), "ð": ("dh",), "s": ("s",), "z": ("z",), "ʃ": ("sh",), "ʒ": ("zh",), "h": ("hh",),
    "tʃ": ("ch",), "dʒ": ("jh",), "l": ("l",), "əl": ("ah", "l"), "ɹ": ("r",), "r": ("r",), "w": ("w",), "j": ("y",),
    "ɪ": ("ih",), "ᵻ": ("ih",), "i": ("iy",), "iː": ("iy",), "ɛ": ("eh",), "e": ("eh",), "æ": ("ae",), "a": ("ae",),
    "ə": ("ah",), "ɐ": ("ah",), "ʌ": ("ah",), "ɚ": ("er",), "ɜː": ("er",), "ɜ": ("er",), "ɑː": ("aa",), "ɑ": ("aa",),
    "ɒ": ("aa",), "ɔː": ("ao",), "ɔ": ("ao",), "ʊ": ("uh",), "uː": ("uw",), "u": ("uw",), "oʊ": ("ow",),
    "əʊ": ("ow",), "oː": ("ow",), "eɪ": ("ey",), "aɪ": ("ay",), "aʊ": ("aw",), "ɔɪ": ("oy",), "ɑ̃": ("aa",),
    "ɑːɹ": ("aa", "r"), "oːɹ": ("ao", "r"), "ɔːɹ": ("ao", "r"), "ɛɹ": ("eh", "r"), "ʊɹ": ("uh", "r"),
    "ɪɹ": ("ih", "r"), "iə": ("iy", "ah"), "ɪə": ("ih", "ah"), "eə": ("eh", "ah"), "ʊə": ("uh", "ah"),
    "aɪɚ": ("ay", "er"), "aɪə": ("ay", "ah"), "aʊɚ": ("aw", "er"), "aʊə": ("aw", "ah"),
}
_MARKS = "ˈˌ'ː̩̃"
# eSpeak's phoneme events come this much after the sound they start: against stage 1's forced
# alignment of its speech of 38 GRID s1 training transcripts (every 20th; none of the test set's),
# the events' phone boundaries were +17.7 ms late on average with en-us, +13.9 ms with en-gb
# (median +10 ms both; local/speak_timing.sh --calibrate true), and the first sound after a pause
# rose ~17 ms before its event. The phones' times are moved this much earlier.
EVENT_LAG_S = 0.015
# ... and a voiceless stop's event later still: eSpeak puts it at the burst, after the closure, which
# the aligner (and the lips: a /p/ closes them) count as the stop's. On the same 38 transcripts p, t
# and k began +50 ms after the aligner's (median of 68, both voices), +30 ms once EVENT_LAG_S was
# taken off, the other phones within 15 ms: their starts are moved this much earlier again.
STOP_CLOSURE_S = 0.03
VOICELESS_STOPS = ("p", "t", "k")

WORKER = Path(__file__).with_name("espeak_worker.py")
EV_WORD, EV_END, EV_PHONEME = 1, 5, 7  # espeak_EVENT_TYPE


class SpeakError(RuntimeError):
    """eSpeak NG missing, a voice it lacks, or speech that cannot be timed; the message says which."""


@dataclass(frozen=True)
class Voice:
    """eSpeak NG's voice (``espeak-ng --voices``: en-us, en-gb, en-gb-scotland, ... and variants such
    as ``en-us+f3``), its rate in words a minute (80-450) and its pitch (0-99, 50 its default)."""

    name: str = "en-us"
    rate: int = 175
    pitch: int = 50

    def check(self) -> Voice:
        if not self.name or any(c.isspace() for c in self.name):
            raise SpeakError(f"eSpeak NG voice {self.name!r}: a voice name (en-us, en-gb, ...) expected")
        if not 80 <= int(self.rate) <= 450:
            raise SpeakError(f"eSpeak NG rate {self.rate}: 80-450 words a minute")
        if not 0 <= int(self.pitch) <= 99:
            raise SpeakError(f"eSpeak NG pitch {self.pitch}: 0-99")
        return self


@dataclass
class Speech:
    """eSpeak NG's speech of a sentence: ``samples`` (int16, mono) at ``rate`` Hz, and the
    phones (ARPAbet, ``sil``/``sp`` for its pauses) and words as it timed them (s, on a 10 ms grid)."""

    samples: np.ndarray
    rate: int
    phones: list[Segment]
    words: list[Segment]
    voice: Voice
    text: str  # what eSpeak read
    events: list[tuple] = field(default_factory=list, repr=False)  # (type, text position, sample, name)

    @property
    def duration(self) -> float:
        return len(self.samples) / self.rate


def espeak_text(words: list[str], breaks: dict[int, str]) -> tuple[str, list[int]]:
    """The text eSpeak reads for the front end's words and breaks (a minor break a comma, a major
    one a full stop), and each word's 1-based character position in it (as eSpeak's events give)."""
    parts, starts, pos = [], [], 1
    for i, w in enumerate(words):
        starts.append(pos)
        token = w + ({"minor": ",", "major": "."}.get(breaks.get(i, ""), ""))
        parts.append(token)
        pos += len(token) + 1
    return " ".join(parts) + ".", starts


def synthesize(text: str, voice: Voice = Voice()) -> tuple[np.ndarray, int, list[tuple]]:
    """(int16 samples, rate, events) of eSpeak NG saying ``text``, in a fresh process
    (vsynth/espeak_worker.py): eSpeak's wave generator carries state from one synthesis to the next
    (its pitch flutter runs on), so that the same text said twice in one process differs by a few
    samples at each phoneme; a process of its own each time makes it deterministic."""
    voice.check()
    request = {"library": os.environ.get("VSYNTH_ESPEAK_LIBRARY") or ctypes.util.find_library("espeak-ng")
               or "libespeak-ng.so.1", "voice": voice.name, "rate": int(voice.rate), "pitch": int(voice.pitch),
               "text": text}
    proc = subprocess.run([sys.executable, "-I", "-S", str(WORKER)], input=json.dumps(request).encode(),
                          capture_output=True, timeout=120)
    if proc.returncode != 0:
        msg = proc.stderr.decode("utf-8", "replace").strip().splitlines()
        msg = msg[-1] if msg else f"exit status {proc.returncode}"
        raise SpeakError(msg.removeprefix("SpeakError: "))
    out = proc.stdout
    (n,) = struct.unpack_from("<I", out, 0)
    head = json.loads(out[4:4 + n])
    samples = np.frombuffer(out[4 + n:], dtype="<i2").astype(np.int16)
    return samples, int(head["rate"]), [tuple(e) for e in head["events"]]


def arpabet(name: str) -> tuple[str, ...]:
    """The ARPAbet phones of one of eSpeak's IPA phoneme names (stress and length marks dropped where
    the name itself is not in the table)."""
    if name in IPA_ARPABET:
        return IPA_ARPABET[name]
    bare = "".join(c for c in name if c not in _MARKS)
    if bare in IPA_ARPABET:
        return IPA_ARPABET[bare]
    raise SpeakError(f"eSpeak NG phoneme {name!r} has no ARPAbet phone in vsynth.speak.IPA_ARPABET")


def timings(events: list[tuple], num_samples: int, rate: int, starts: list[int], words: list[str],
            lengths: list[int] | None = None) -> tuple[list[Segment], list[Segment]]:
    """Phones and words (s, 10 ms grid) from eSpeak's events. Pauses (phonemes without a name, and
    the audio before the first phoneme and after the last) are ``sil`` at the ends and ``sp``
    inside; every time is EVENT_LAG_S earlier than the event's, a voiceless stop's start STOP_CLOSURE_S
    earlier again (at least 10 ms after the phone before). Each phoneme belongs to the word
    whose WORD event came last before it, the word found
    by its character position among ``starts`` (words in order). eSpeak says some pairs of words
    as one ("on the"): their phonemes are shared out in order, in proportion to ``lengths`` (each
    word's phones in the front end's pronunciation; 1 each by default), at least one a word."""
    lengths = lengths or [1] * len(words)
    units: list[tuple[int, str, list | None]] = []  # (start sample, phone or "", [first, last] word)
    group, current = None, -1
    end = num_samples
    for kind, textpos, sample_, name in events:
        if kind == EV_WORD:
            # the next word's event (eSpeak puts the first word after a full stop one character early,
            # on the space); a word of the text said in two parts: the same word again; words eSpeak
            # said as one with the word before ("on the": no event for "the") join that word's group
            new = current
            while new + 1 < len(starts) and textpos >= starts[new + 1] - 1:
                new += 1
            if new != current:
                if group is not None:
                    group[1] = new - 1
                group = [new, new]
                current = new
        elif kind == EV_PHONEME:
            if name:
                for ph in arpabet(name):
                    units.append((sample_, ph, group))
            else:
                units.append((sample_, "", None))
        elif kind == EV_END:
            end = min(max(sample_, 0), num_samples) or num_samples
    if not any(u[1] for u in units):
        raise SpeakError("eSpeak NG gave no phonemes")
    # phones sharing one event's start split its time evenly
    rows: list[list] = []
    k = 0
    while k < len(units):
        j = k
        while j + 1 < len(units) and units[j + 1][0] == units[k][0] and units[k][1] and units[j + 1][1]:
            j += 1
        stop = units[j + 1][0] if j + 1 < len(units) else end
        span = (stop - units[k][0]) / (j - k + 1)
        for m in range(k, j + 1):
            rows.append([units[k][0] + (m - k) * span, units[m][1], units[m][2]])
        k = j + 1
    lag, closure = EVENT_LAG_S, STOP_CLOSURE_S
    bounds = [max(r[0] / rate - lag - (closure if r[1] in VOICELESS_STOPS else 0.0), 0.0) for r in rows]
    bounds.append(end / rate)
    if bounds[0] > 0:
        rows.insert(0, [0, "", None])
        bounds.insert(0, 0.0)
    grid = [0.0]
    for b in bounds[1:]:
        grid.append(max(round(b, 2), round(grid[-1] + 0.01, 2)))
    phones: list[Segment] = []
    owner: list = []
    for (_, ph, g), a, b in zip(rows, grid[:-1], grid[1:]):
        if not ph and phones and phones[-1].symbol == "sp":
            phones[-1] = Segment(phones[-1].start, b, "sp")
            continue
        phones.append(Segment(a, b, ph or "sp"))
        owner.append(g if ph else None)
    if phones[0].symbol == "sp":
        phones[0] = Segment(phones[0].start, phones[0].end, "sil")
    if phones[-1].symbol == "sp":
        phones[-1] = Segment(phones[-1].start, phones[-1].end, "sil")
    else:
        phones.append(Segment(phones[-1].end, round(phones[-1].end + 0.01, 2), "sil"))
        owner.append(None)
    owner = [tuple(o) if o is not None else None for o in owner]
    word_of: list[int | None] = [None] * len(phones)
    for g in dict.fromkeys(o for o in owner if o is not None):
        mine = [i for i, o in enumerate(owner) if o == g]
        a, b = g
        if len(mine) < b - a + 1:
            raise SpeakError(f"eSpeak NG said {' '.join(words[a:b + 1])!r} in {len(mine)} phonemes, fewer than "
                             "its words")
        cum = np.cumsum(lengths[a:b + 1]) / sum(lengths[a:b + 1])
        cuts, prev = [], 0
        for q, c in enumerate(cum):
            cut = int(round(c * len(mine)))
            cut = min(max(cut, prev + 1), len(mine) - (b - a - q))
            cuts.append(cut)
            prev = cut
        lo = 0
        for q, cut in enumerate(cuts):
            for i in mine[lo:cut]:
                word_of[i] = a + q
            lo = cut
    out_words = []
    for i, w in enumerate(words):
        mine = [p for p, o in zip(phones, word_of) if o == i]
        if not mine:
            raise SpeakError(f"eSpeak NG said no phonemes for word {i + 1} ({w!r})")
        out_words.append(Segment(mine[0].start, mine[-1].end, w))
    return phones, out_words


def speak(words: list[str], breaks: dict[int, str] | None = None, voice: Voice = Voice(),
          lengths: list[int] | None = None) -> Speech:
    """eSpeak NG saying the front end's ``words`` (with its phrase ``breaks``), with the timings of
    :func:`timings` (``lengths``: each word's phones in the front end's pronunciation)."""
    if not words:
        raise SpeakError("no words to speak")
    text, starts = espeak_text(list(words), breaks or {})
    samples, rate, events = synthesize(text, voice)
    if len(samples) == 0:
        raise SpeakError(f"eSpeak NG made no audio for {text!r}")
    phones, timed_words = timings(events, len(samples), rate, starts, list(words), lengths)
    return Speech(samples, rate, phones, timed_words, voice, text, events)


def write_wav(path: str | os.PathLike, samples: np.ndarray, rate: int) -> None:
    """16-bit mono PCM wav of int16 samples, written atomically."""
    import wave

    from vsynth.utils.fileio import atomic_write

    pcm = np.asarray(samples, np.int16).astype("<i2")
    with atomic_write(path, "wb") as f:
        with wave.open(f, "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(int(rate))
            w.writeframes(pcm.tobytes())

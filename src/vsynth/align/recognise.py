"""Phones from audio alone: speech recognition with pocketsphinx's bundled en-us models.

Three ways to get the words, and so the phones, of a recording nobody transcribed:

- ``lm``: the general English trigram (``en-us.lm.bin``) and pocketsphinx's dictionary give words,
  which are then force-aligned to phones exactly as stage 1 aligns a transcript
  (:class:`vsynth.align.sphinx.PhoneAligner`);
- ``grammar``: the same, with the search constrained by a JSGF grammar (GRID's ships as
  ``local/grid/grid.jsgf``) or by a word list (any sequence of the listed words);
- ``allphone``: a phone loop with the bundled phone bigram (``en-us-phone.lm.bin``); no words.
  Its phones are grouped into pseudo-words, one per syllable (``b_ih_n``), so that the labels'
  syllable and word levels still have something to describe.

With ``fallback`` on, a piece whose words are unreliable goes to the phone loop instead: when no
word is recognised, when the recognised words cannot be aligned, or when their mean word posterior
(pocketsphinx's lattice posteriors, ``seg().prob``) is below ``min_confidence``. Each result says
which path it took.

Long recordings are cut at pauses into pieces of at most ``max_piece`` seconds
(:func:`cut_at_pauses`); each piece is decoded from freshly initialised features, so the result
does not depend on what came before, and the pieces' phones are joined on one time axis, the
silences between pieces becoming pauses (``sp``).
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vsynth.align.sphinx import FRAMES_PER_SECOND, SAMPLE_RATE, AlignError, PhoneAligner
from vsynth.data.ctm import Segment
from vsynth.labels.syllabify import syllabify
from vsynth.phones import CMUDICT_PHONES, SHORT_PAUSE, SILENCE

MODES = ("lm", "grammar", "allphone")
SAMPLES_PER_FRAME = SAMPLE_RATE // FRAMES_PER_SECOND
_VARIANT = re.compile(r"\(\d+\)$")


class RecogniseError(RuntimeError):
    """A recording that cannot be recognised; the message names it."""


def model_path(name: str) -> str:
    import pocketsphinx

    return os.path.join(pocketsphinx.get_model_path(), "en-us", name)


# ----------------------------------------------------------------------------- pauses and pieces


def frame_energy_db(samples: np.ndarray) -> np.ndarray:
    """Log energy (dB re full scale) of each 10 ms frame."""
    n = len(samples) // SAMPLES_PER_FRAME
    x = np.asarray(samples[: n * SAMPLES_PER_FRAME], dtype=np.float64).reshape(n, SAMPLES_PER_FRAME) / 32768.0
    return 10 * np.log10(np.mean(x * x, axis=1) + 1e-12)


def speech_frames(samples: np.ndarray, floor_db: float = -55.0, above_noise_db: float = 12.0) -> np.ndarray:
    """A boolean per 10 ms frame: louder than both an absolute floor and the recording's noise level
    (its 10th energy percentile) by ``above_noise_db``. Silence, and a steady noise, have none."""
    e = frame_energy_db(samples)
    if e.size == 0:
        return np.zeros(0, dtype=bool)
    noise = np.percentile(e, 10)
    return (e > floor_db) & (e > noise + above_noise_db)


def cut_at_pauses(
    samples: np.ndarray,
    max_piece: float = 20.0,
    min_piece: float = 2.0,
    min_pause: float = 0.3,
    speech: np.ndarray | None = None,
) -> list[tuple[int, int]]:
    """Cut a recording into contiguous pieces of at most ``max_piece`` seconds (and at least
    ``min_piece``), each cut in the middle of the last pause of at least ``min_pause`` seconds the
    piece can reach, so that pieces are as long as allowed; failing that, in the longest non-speech
    stretch, or at the quietest frame. Returns (start, end) sample ranges that cover the recording.
    ``speech`` is :func:`speech_frames` of the recording, where the caller has it already."""
    n = len(samples)
    max_len, min_len = int(max_piece * SAMPLE_RATE), int(min_piece * SAMPLE_RATE)
    if n <= max_len:
        return [(0, n)]
    if speech is None:
        speech = speech_frames(samples)
    energy = frame_energy_db(samples)
    pieces, start = [], 0
    while n - start > max_len:
        lo = (start + min_len) // SAMPLES_PER_FRAME
        hi = (start + max_len) // SAMPLES_PER_FRAME
        runs = []  # the runs of non-speech frames in [lo, hi)
        f = lo
        while f < hi:
            if speech[f]:
                f += 1
                continue
            g = f
            while g < hi and not speech[g]:
                g += 1
            runs.append((f, g))
            f = g
        pauses = [r for r in runs if r[1] - r[0] >= min_pause * FRAMES_PER_SECOND]
        best = None
        if pauses:  # the last real pause: pieces as long as allowed
            best = sum(pauses[-1]) // 2
        elif runs:
            f, g = max(runs, key=lambda r: r[1] - r[0])
            best = (f + g) // 2
        if best is None:
            best = lo + int(np.argmin(energy[lo:hi]))
        cut = best * SAMPLES_PER_FRAME
        pieces.append((start, cut))
        start = cut
    pieces.append((start, n))
    return pieces


# ----------------------------------------------------------------------------- results


@dataclass
class Recognition:
    path: str  # what produced the phones: lm | grammar | allphone (the fallback included)
    words: list[Segment]  # the recognised words (allphone: its pseudo-words), no silences
    phones: list[Segment]  # the whole recording, 41-symbol set, 10 ms
    confidence: float  # mean word posterior of the word path (nan where not computed)
    fallback: bool = False  # the word path was unreliable and the phone loop took over
    reason: str = ""  # why it fell back
    pieces: list[dict] = field(default_factory=list)  # per piece: start, end, path, confidence, reason

    @property
    def text(self) -> list[str]:
        return [w.symbol for w in self.words]


def pseudo_words(phones: list[Segment]) -> list[Segment]:
    """One pseudo-word per syllable of each stretch between pauses, named by its phones (``b_ih_n``)."""
    words, run = [], []
    for p in phones + [Segment(0, 0, SILENCE)]:
        if p.symbol in (SILENCE, SHORT_PAUSE):
            if run:
                for syl in syllabify([q.symbol for q in run]):
                    seg = [run[i] for i in syl]
                    words.append(Segment(seg[0].start, seg[-1].end, "_".join(q.symbol for q in seg)))
            run = []
        else:
            run.append(p)
    return words


def _add(out: list[Segment], symbol: str, start: float, end: float) -> None:
    if end <= start + 1e-9:
        return
    if out and out[-1].symbol in (SILENCE, SHORT_PAUSE) and symbol in (SILENCE, SHORT_PAUSE):
        out[-1] = Segment(out[-1].start, end, out[-1].symbol)
    else:
        out.append(Segment(start, end, symbol))


def join_pieces(parts: list[tuple[float, list[Segment], list[Segment]]], end: float) -> tuple[list, list]:
    """Join (offset, phones, words) of consecutive pieces on one time axis: silences inside the
    recording, and any gap between segments, become pauses (sp), adjacent silences merge, the first
    and last stay ``sil``."""
    phones: list[Segment] = []
    words: list[Segment] = []
    for offset, ph, wd in parts:
        for p in ph:
            symbol = SHORT_PAUSE if p.symbol == SILENCE else p.symbol
            start, stop = round(p.start + offset, 2), round(p.end + offset, 2)
            if phones and start > phones[-1].end + 1e-9:  # a gap a decoder left: a pause
                _add(phones, SHORT_PAUSE, phones[-1].end, start)
            _add(phones, symbol, start, stop)
        words += [Segment(round(w.start + offset, 2), round(w.end + offset, 2), w.symbol) for w in wd]
    if not phones:
        return [Segment(0.0, end, SILENCE)], words
    if phones[0].symbol == SHORT_PAUSE:
        phones[0] = Segment(phones[0].start, phones[0].end, SILENCE)
    if phones[-1].symbol == SHORT_PAUSE:
        phones[-1] = Segment(phones[-1].start, phones[-1].end, SILENCE)
    if phones[0].start > 0:
        phones.insert(0, Segment(0.0, phones[0].start, SILENCE))
    if phones[-1].end < end - 1e-9:
        if phones[-1].symbol == SILENCE:
            phones[-1] = Segment(phones[-1].start, end, SILENCE)
        else:
            phones.append(Segment(phones[-1].end, end, SILENCE))
    return phones, words


def unigram_arpa(words: list[str]) -> str:
    """An ARPA language model in which each of ``words`` (and the sentence end) is equally likely
    after any word: the word-list mode's word loop."""
    if not words:
        raise RecogniseError("the word list is empty")
    logp = -math.log10(len(words) + 1)
    lines = ["\\data\\", f"ngram 1={len(words) + 2}", "", "\\1-grams:", "-99.0000 <s>", f"{logp:.4f} </s>"]
    lines += [f"{logp:.4f} {w}" for w in words]
    return "\n".join(lines + ["", "\\end\\", ""])


# ----------------------------------------------------------------------------- the recogniser


class Recogniser:
    """pocketsphinx set up for one mode; reuse one for many recordings.

    ``grammar`` is a JSGF file, ``words`` a list of words (a word loop); either selects the grammar
    mode. ``extra`` holds pronunciations of words neither dictionary has (word -> phones).
    """

    def __init__(
        self,
        mode: str = "lm",
        grammar: str | os.PathLike | None = None,
        words: list[str] | None = None,
        fallback: bool = True,
        min_confidence: float = 0.0,
        lw: float | None = None,
        extra: dict[str, list[str]] | None = None,
    ):
        from pocketsphinx import Decoder

        if mode not in MODES:
            raise RecogniseError(f"unknown recognition mode '{mode}' (expected one of {', '.join(MODES)})")
        if mode == "grammar" and grammar is None and not words:
            raise RecogniseError("the grammar mode needs a JSGF grammar or a word list")
        self.mode, self.fallback, self.min_confidence = mode, fallback, min_confidence
        self.aligner = PhoneAligner(extra)
        self._phone_loop = None
        if mode == "allphone":
            self.decoder = None
            return
        kwargs = {"lw": lw} if lw is not None else {}
        if mode == "lm":
            self.decoder = Decoder(samprate=SAMPLE_RATE, loglevel="FATAL", **kwargs)
            return
        self.decoder = Decoder(samprate=SAMPLE_RATE, loglevel="FATAL", lm=None, **kwargs)
        if grammar is not None:
            text = Path(grammar).read_text(encoding="utf-8")
            what, vocabulary = str(grammar), set(re.findall(r"(?<![<#\w])[a-z][a-z'.]*", _grammar_body(text)))
        else:
            what, vocabulary = "the word list", {w.lower() for w in words if w.strip()}
        for w in sorted(vocabulary):
            try:
                self.aligner.ensure_word(w, self.decoder)
            except AlignError as e:
                raise RecogniseError(f"{what}: {e}") from e
        if grammar is None:  # a word loop: a uniform unigram, far faster to search than a looping FSG

            with tempfile.TemporaryDirectory() as tmp:
                arpa = Path(tmp) / "words.arpa"
                arpa.write_text(unigram_arpa(sorted(vocabulary)), encoding="utf-8")
                self.decoder.add_lm_file("grammar", str(arpa))
        else:
            try:
                self.decoder.add_jsgf_string("grammar", text)
            except (ValueError, RuntimeError) as e:
                raise RecogniseError(f"{what}: not a JSGF grammar pocketsphinx can read ({e})") from e
        self.decoder.activate_search("grammar")

    def phone_loop(self):
        if self._phone_loop is None:
            from pocketsphinx import Decoder

            self._phone_loop = Decoder(samprate=SAMPLE_RATE, loglevel="FATAL", lm=None)
            self._phone_loop.add_allphone_file("allphone", model_path("en-us-phone.lm.bin"))
            self._phone_loop.activate_search("allphone")
        return self._phone_loop

    @staticmethod
    def _decode(decoder, samples: np.ndarray) -> list:
        decoder.reinit_feat()
        decoder.start_utt()
        decoder.process_raw(np.asarray(samples, dtype=np.int16).tobytes(), full_utt=True)
        decoder.end_utt()
        return list(decoder.seg())

    def _allphone(self, samples: np.ndarray) -> list[Segment]:
        phones: list[Segment] = []
        for seg in self._decode(self.phone_loop(), samples):
            name = seg.word.lower()
            symbol = name if name in CMUDICT_PHONES else SHORT_PAUSE
            _add(phones, symbol, seg.start_frame / FRAMES_PER_SECOND, (seg.end_frame + 1) / FRAMES_PER_SECOND)
        return phones

    def _words(self, utt: str, samples: np.ndarray) -> tuple[list[str], float]:
        segs = [s for s in self._decode(self.decoder, samples) if not s.word.startswith(("<", "[", "+"))]
        words = [_VARIANT.sub("", s.word).lower() for s in segs]
        probs = [min(max(float(s.prob), 0.0), 1.0) for s in segs]
        return words, (float(np.mean(probs)) if probs else math.nan)

    def recognise_piece(self, utt: str, samples: np.ndarray) -> tuple[str, list, list, float, str]:
        """(path, phones, words, confidence, fallback reason) of one piece, times from its start."""
        if self.mode == "allphone":
            phones = self._allphone(samples)
            return "allphone", phones, pseudo_words(phones), math.nan, ""
        words, confidence = self._words(utt, samples)
        reason = ""
        if not words:
            reason = "no words recognised"
        elif self.mode == "lm" and confidence < self.min_confidence:
            reason = f"mean word posterior {confidence:.2f} < {self.min_confidence:.2f}"
        else:
            try:
                al = self.aligner.align(utt, samples, words)
                return self.mode, al.phones, al.words, confidence, ""
            except AlignError as e:
                reason = f"the recognised words could not be aligned ({e})"
        if not self.fallback:
            raise RecogniseError(f"{utt}: {reason}, and the phone-loop fallback is off")
        phones = self._allphone(samples)
        return "allphone", phones, pseudo_words(phones), confidence, reason

    def recognise(
        self, utt: str, samples: np.ndarray, max_piece: float = 20.0, progress=None, pieces=None
    ) -> Recognition:
        """Recognise one recording (mono int16 at 16 kHz), piece by piece; ``progress(k, n, start,
        end)`` is called after each piece. ``pieces``: its cut_at_pauses(samples, max_piece), where
        the caller has them already."""
        speech = speech_frames(samples)
        if not speech.sum() >= 10:  # 100 ms of speech at the least
            raise RecogniseError(f"{utt}: no speech found (silence, or a steady noise, only)")
        if pieces is None:
            pieces = cut_at_pauses(samples, max_piece, speech=speech)
        parts, info = [], []
        for k, (a, b) in enumerate(pieces):
            if speech[a // SAMPLES_PER_FRAME : b // SAMPLES_PER_FRAME].sum() < 10:  # a piece of pause alone
                pause = [Segment(0.0, round((b - a) / SAMPLE_RATE, 2), SILENCE)]
                path, phones, words, confidence, reason = "silence", pause, [], math.nan, ""
            else:
                path, phones, words, confidence, reason = self.recognise_piece(utt, samples[a:b])
            parts.append((a / SAMPLE_RATE, phones, words))
            info.append(
                {
                    "start": a / SAMPLE_RATE,
                    "end": b / SAMPLE_RATE,
                    "path": path,
                    "confidence": confidence,
                    "reason": reason,
                }
            )
            if progress:
                progress(k + 1, len(pieces), a / SAMPLE_RATE, b / SAMPLE_RATE)
        end = (len(samples) // SAMPLES_PER_FRAME) / FRAMES_PER_SECOND
        phones, words = join_pieces(parts, end)
        if not words:
            raise RecogniseError(f"{utt}: no speech recognised")
        paths = {p["path"] for p in info} - {"silence"}
        path = paths.pop() if len(paths) == 1 else "mixed"
        fell = [p for p in info if p["reason"]]
        conf = [p["confidence"] for p in info if not math.isnan(p["confidence"])]
        return Recognition(
            path,
            words,
            phones,
            float(np.mean(conf)) if conf else math.nan,
            bool(fell),
            "; ".join(sorted({p["reason"].split(" (")[0] for p in fell})),
            info,
        )


def _grammar_body(text: str) -> str:
    """The rule bodies of a JSGF grammar (header, comments, rule names, tags and weights removed),
    for finding its words."""
    text = re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)
    text = re.sub(r"#JSGF[^;]*;|grammar\s+[\w.]+\s*;|import\s+[^;]*;", " ", text)
    bodies = [b.split("=", 1)[1] for b in text.split(";") if "=" in b]
    body = " ".join(bodies)
    body = re.sub(r"\{[^}]*\}|/[^/]*/|<[^>]*>", " ", body)
    return body.lower()

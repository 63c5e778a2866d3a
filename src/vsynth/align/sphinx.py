"""Phone forced alignment with pocketsphinx's bundled en-us model, constrained to the transcript.

Mapping onto the 41-symbol set (documented in conf/phones.txt):
- the 39 CMUdict phones of pocketsphinx's model map to themselves, lower-cased;
- pocketsphinx's silence and filler words (``<sil>``, ``<s>``, ``</s>``, ``[NOISE]``, ``[SPEECH]``)
  become ``sil`` before the first and after the last word, and ``sp`` between words;
- adjacent silences of the same kind are merged.
Times are in pocketsphinx frames of 10 ms.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from vsynth.data.ctm import Segment
from vsynth.phones import CMUDICT_PHONES, SHORT_PAUSE, SILENCE, normalise_phone
from vsynth.text.lexicon import cmudict

FRAMES_PER_SECOND = 100  # pocketsphinx frames of 10 ms
SAMPLE_RATE = 16000
_VARIANT = re.compile(r"\(\d+\)$")
# the second search's beams, where the default ones (1e-48 and so on) find no alignment
WIDE_BEAMS = {"beam": 1e-120, "wbeam": 1e-100, "pbeam": 1e-120, "lpbeam": 1e-100, "lponlybeam": 1e-100}


class AlignError(RuntimeError):
    """An utterance that could not be aligned; the message names it."""


def _is_filler(word: str) -> bool:
    return word.startswith("<") or word.startswith("[") or word.startswith("+")


@dataclass
class Alignment:
    words: list[Segment]  # the transcript's words, no silences
    phones: list[Segment]  # the full utterance, 41-symbol set


class PhoneAligner:
    """A pocketsphinx decoder set up for forced alignment; reuse one for many utterances.

    Each utterance starts from freshly initialised features (``reinit_feat``) so that the result
    does not depend on which utterances came before: alignments are the same whatever the split.
    """

    def __init__(self, extra_pronunciations: dict[str, list[str]] | None = None, retry_wide: bool = False):
        """``retry_wide``: where the default beams find no alignment, search again with WIDE_BEAMS
        (for synthetic speech, eSpeak NG's, whose transcript is known to be right: the wide search
        also forces a wrong transcript onto a recording, which the default one refuses)."""
        from pocketsphinx import Decoder

        self.decoder = Decoder(samprate=SAMPLE_RATE, bestpath=False, loglevel="FATAL")
        self._wide = None
        self.retry_wide = retry_wide
        self._cmudict = None
        self._extra = extra_pronunciations or {}

    def ensure_word(self, word: str, decoder=None, utt: str | None = None) -> None:
        """Add ``word`` to ``decoder``'s dictionary (default: the aligner's) from the extra
        pronunciations or CMUdict where pocketsphinx's dictionary lacks it."""
        decoder = decoder or self.decoder
        if decoder.lookup_word(word) is not None:
            return
        pron = self._extra.get(word)
        if pron is None:
            if self._cmudict is None:
                self._cmudict = cmudict()
            prons = self._cmudict.get(word)
            pron = prons[0] if prons else None
        if pron is None:
            where = f"utterance {utt}: " if utt else ""
            raise AlignError(f"{where}word '{word}' is in neither pocketsphinx's nor CMUdict's dictionary")
        phones = [normalise_phone(p).upper() for p in pron]
        decoder.add_word(word, " ".join(phones), True)

    @staticmethod
    def _run(decoder, audio: bytes) -> None:
        decoder.start_utt()
        decoder.process_raw(audio, full_utt=True)
        decoder.end_utt()

    def _decode(self, decoder, words: list[str], audio: bytes, utt: str):
        for w in words:
            self.ensure_word(w, decoder, utt)
        decoder.reinit_feat()
        decoder.set_align_text(" ".join(words))
        self._run(decoder, audio)
        decoder.set_alignment()
        self._run(decoder, audio)
        return decoder.get_alignment()

    def align(self, utt: str, samples: np.ndarray, words: list[str]) -> Alignment:
        """The transcript's words and phones aligned to 16 kHz int16 ``samples``. With ``retry_wide``,
        where the search with pocketsphinx's default beams finds no alignment (it prunes the only
        path: 7 of 20 eSpeak NG sentences, no GRID recording), it is searched again with WIDE_BEAMS."""
        if not words:
            raise AlignError(f"utterance {utt}: empty transcript")
        words = [w.lower() for w in words]
        audio = np.asarray(samples, dtype=np.int16).tobytes()
        num_frames = len(samples) // (SAMPLE_RATE // FRAMES_PER_SECOND)
        try:
            aligned = self._decode(self.decoder, words, audio, utt)
        except RuntimeError as e:
            if not self.retry_wide:
                raise AlignError(f"utterance {utt}: pocketsphinx found no alignment ({e})") from e
            aligned = None
        if aligned is None and self.retry_wide:
            if self._wide is None:
                from pocketsphinx import Decoder

                self._wide = Decoder(samprate=SAMPLE_RATE, bestpath=False, loglevel="FATAL", **WIDE_BEAMS)
            try:
                aligned = self._decode(self._wide, words, audio, utt)
            except RuntimeError as e:
                raise AlignError(f"utterance {utt}: pocketsphinx found no alignment ({e})") from e
        if aligned is None:
            raise AlignError(f"utterance {utt}: pocketsphinx found no alignment")
        entries = [(w.name, w.start, w.duration, [(p.name, p.start, p.duration) for p in w]) for w in aligned]
        return self._to_segments(utt, entries, words, num_frames)

    @staticmethod
    def _to_segments(utt, entries, words, num_frames) -> Alignment:
        got = [_VARIANT.sub("", name).lower() for name, *_ in entries if not _is_filler(name)]
        if got != words:
            raise AlignError(
                f"utterance {utt}: aligned words '{' '.join(got)}' do not match the transcript '{' '.join(words)}'"
            )
        word_positions = [i for i, (name, *_) in enumerate(entries) if not _is_filler(name)]
        first, last = word_positions[0], word_positions[-1]
        word_segs: list[Segment] = []
        phone_segs: list[Segment] = []

        def add_phone(symbol: str, start: int, dur: int) -> None:
            if dur <= 0:
                return
            s, e = start / FRAMES_PER_SECOND, (start + dur) / FRAMES_PER_SECOND
            if phone_segs and phone_segs[-1].symbol == symbol and symbol in (SILENCE, SHORT_PAUSE):
                phone_segs[-1] = Segment(phone_segs[-1].start, e, symbol)
            else:
                phone_segs.append(Segment(s, e, symbol))

        for i, (name, start, dur, phones) in enumerate(entries):
            if _is_filler(name):
                add_phone(SILENCE if i < first or i > last else SHORT_PAUSE, start, dur)
                continue
            word_segs.append(
                Segment(start / FRAMES_PER_SECOND, (start + dur) / FRAMES_PER_SECOND, _VARIANT.sub("", name).lower())
            )
            for pname, pstart, pdur in phones:
                symbol = (
                    normalise_phone(pname)
                    if pname.lower() in CMUDICT_PHONES
                    else (SILENCE if i < first or i > last else SHORT_PAUSE)
                )
                add_phone(symbol, pstart, pdur)
        # Cover the whole utterance: a leading gap or trailing remainder is silence.
        if phone_segs and phone_segs[0].start > 0:
            phone_segs.insert(0, Segment(0.0, phone_segs[0].start, SILENCE))
        end = num_frames / FRAMES_PER_SECOND
        if phone_segs and phone_segs[-1].end < end - 1e-9:
            if phone_segs[-1].symbol == SILENCE:
                phone_segs[-1] = Segment(phone_segs[-1].start, end, SILENCE)
            else:
                phone_segs.append(Segment(phone_segs[-1].end, end, SILENCE))
        return Alignment(word_segs, phone_segs)


def boundary_agreement(
    ref: dict[str, list[Segment]], hyp: dict[str, list[Segment]], tolerance_s: float = 0.04
) -> dict[str, float]:
    """Compare word boundaries (each word's start and end) of two word alignments.

    Silences and pauses in ``ref`` are ignored; utterances whose word sequences differ are skipped.
    Returns the mean absolute difference in ms, the share within ``tolerance_s``, and counts.
    """
    diffs: list[float] = []
    compared = 0
    for utt, hyp_words in hyp.items():
        ref_words = [s for s in ref.get(utt, []) if s.symbol not in (SILENCE, SHORT_PAUSE)]
        if [s.symbol for s in ref_words] != [s.symbol for s in hyp_words]:
            continue
        compared += 1
        for r, h in zip(ref_words, hyp_words):
            diffs.extend([abs(r.start - h.start), abs(r.end - h.end)])
    d = np.asarray(diffs)
    return {
        "utterances": compared,
        "boundaries": int(d.size),
        "mean_abs_diff_ms": float(d.mean() * 1000) if d.size else float("nan"),
        "within_tolerance": float((d <= tolerance_s + 1e-9).mean()) if d.size else float("nan"),
        "tolerance_ms": tolerance_s * 1000,
    }

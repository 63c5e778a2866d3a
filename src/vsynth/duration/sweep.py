"""The length sweep (issue 39): sentences of 4 to 128 words drawn from a fixed word list, timed from
their text alone by the duration model, and their speaking rate against the speaker's own.

The sentences go through the same code as ``local/animate.sh``'s text path: the text front end
(normalisation, CMUdict, letter to sound), stage 6's labels of the untimed phones and the duration
model (:func:`vsynth.duration.model.time_utterance`, the code of ``steps/time_text.sh``).

Rate figures of a timed utterance: words per minute over its speech (first word's start to last
word's end, pauses inside included), syllables (vowels) per second over the same span, and the
median duration of its speech phones (no sil or sp). The speaker's figures are the medians of the
same over a data dir's forced alignments.
"""

from __future__ import annotations

import os
import random
from dataclasses import asdict, dataclass

import numpy as np

from vsynth.data.ctm import Segment, read_ctm
from vsynth.duration.model import DurationModel, label_utterance, time_utterance
from vsynth.labels.context import StressLexicon, build_structure, full_context_labels
from vsynth.phones import SHORT_PAUSE, SILENCE, VOWELS
from vsynth.text.frontend import Frontend

LENGTHS = (4, 8, 16, 32, 64, 128)


def read_word_list(path: str | os.PathLike) -> list[str]:
    words = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            w = line.split("#", 1)[0].strip()
            if w:
                words.append(w)
    if len(set(words)) != len(words) or not words:
        raise ValueError(f"{path}: a word list needs words, each once")
    return words


def sweep_sentences(
    words: list[str], lengths=LENGTHS, per_length: int = 3, seed: int = 0, comma_every: int = 0
) -> list[tuple[str, str]]:
    """``per_length`` sentences of each length, words drawn with replacement by a seeded generator;
    with ``comma_every`` 0 no punctuation inside (one phrase: the hardest case for the durations),
    else a comma after every ``comma_every`` words. Ids ``len<length>-<k>``."""
    rng = random.Random(seed)
    out = []
    for n in lengths:
        for k in range(per_length):
            drawn = [rng.choice(words) for _ in range(n)]
            if comma_every:
                drawn = [w + ("," if (i + 1) % comma_every == 0 and i + 1 < n else "") for i, w in enumerate(drawn)]
            text = " ".join(drawn)
            out.append((f"len{n:03d}-{k}", text[0].upper() + text[1:] + "."))
    return out


@dataclass
class Rate:
    words: int
    speech_s: float  # first word's start to last word's end
    wpm: float
    syllables_per_s: float
    median_phone_ms: float  # speech phones
    p10_phone_ms: float
    p90_phone_ms: float
    pauses: int  # sp inside the speech
    median_pause_ms: float  # nan without pauses

    def dict(self) -> dict:
        return asdict(self)


def rate_of(phones: list[Segment], words: list[Segment]) -> Rate:
    spoken = [w for w in words if w.symbol not in (SILENCE, SHORT_PAUSE)]
    if not spoken:
        raise ValueError("no words")
    span = spoken[-1].end - spoken[0].start
    speech = [p for p in phones if p.symbol not in (SILENCE, SHORT_PAUSE)]
    syllables = sum(p.symbol in VOWELS for p in speech)
    pauses = [p.end - p.start for p in phones if p.symbol == SHORT_PAUSE and spoken[0].start < p.start < spoken[-1].end]
    return Rate(
        len(spoken),
        span,
        60.0 * len(spoken) / span,
        syllables / span,
        float(np.median([p.end - p.start for p in speech]) * 1000),
        float(np.percentile([p.end - p.start for p in speech], 10) * 1000),
        float(np.percentile([p.end - p.start for p in speech], 90) * 1000),
        len(pauses),
        float(np.median(pauses) * 1000) if pauses else float("nan"),
    )


def phone_mean_ratio(phones: list[Segment], means: dict[str, float], rate: float) -> float:
    """The speech phones' total duration over the speaker's mean durations of the same phones (the
    duration model's per-phone baseline, frames at ``rate``; a phone training never had takes the
    mean of the means): 1 is the speaker's average pace, whatever the words."""
    overall = float(np.mean(list(means.values())))
    speech = [p for p in phones if p.symbol not in (SILENCE, SHORT_PAUSE)]
    return sum(p.end - p.start for p in speech) / (sum(means.get(p.symbol, overall) for p in speech) / rate)


def speaker_rate(phones_ctm: str | os.PathLike, words_ctm: str | os.PathLike) -> dict:
    """The medians of :func:`rate_of` over the utterances of a forced alignment, and the number of
    utterances."""
    phones, words = read_ctm(phones_ctm), read_ctm(words_ctm)
    rates = [rate_of(phones[u], words[u]) for u in sorted(set(phones) & set(words))]
    if not rates:
        raise ValueError(f"{phones_ctm}, {words_ctm}: no utterance in both")
    speech = [d for u in phones for d in [p.end - p.start for p in phones[u] if p.symbol not in (SILENCE, SHORT_PAUSE)]]
    pauses = [r.median_pause_ms for r in rates if r.pauses]
    return {
        "utterances": len(rates),
        "words": float(np.median([r.words for r in rates])),
        "wpm": float(np.median([r.wpm for r in rates])),
        "wpm_p5": float(np.percentile([r.wpm for r in rates], 5)),
        "wpm_p95": float(np.percentile([r.wpm for r in rates], 95)),
        "syllables_per_s": float(np.median([r.syllables_per_s for r in rates])),
        "median_phone_ms": float(np.median(speech) * 1000),
        "p10_phone_ms": float(np.percentile(speech, 10) * 1000),
        "p90_phone_ms": float(np.percentile(speech, 90) * 1000),
        "utterances_with_pauses": len(pauses),
        "median_pause_ms": float(np.median(pauses)) if pauses else float("nan"),
    }


def time_text(frontend: Frontend, model: DurationModel, utt: str, text: str, pause_threshold: float = 0.1):
    """``text`` timed from itself alone: (timed phones, timed words, share of phones clipped)."""
    sent = frontend.sentence(utt, text)
    phones, words, prons = frontend.untimed(sent)
    st = build_structure(
        utt, phones, words, sent.words, StressLexicon({w: p for w, (p, _) in prons.items()}), pause_threshold
    )
    u = label_utterance(utt, full_context_labels(st), f"sentence {utt}")
    timed, timed_words, outside, _ = time_utterance(model, u, phones, words, model.featuriser())
    return timed, timed_words, float(outside.mean())


def run_sweep(frontend: Frontend, model: DurationModel, sentences: list[tuple[str, str]]) -> list[dict]:
    """Each sentence timed from its text: its :class:`Rate`, its :func:`phone_mean_ratio`, the share of
    its phones whose inputs were clipped, and its length with silences (s)."""
    rows = []
    for utt, text in sentences:
        phones, words, clipped = time_text(frontend, model, utt, text)
        r = rate_of(phones, words)
        ratio = phone_mean_ratio(phones, model.phone_means, model.config.frame_rate)
        rows.append({"utt": utt, "length": int(utt[3:6]), **r.dict(), "phone_mean_ratio": ratio,
                     "clipped": clipped, "total_s": phones[-1].end})
    return rows


FIGURES = ("wpm", "syllables_per_s", "median_phone_ms", "p10_phone_ms", "p90_phone_ms", "phone_mean_ratio",
           "median_pause_ms", "speech_s", "total_s", "clipped")


def by_length(rows: list[dict]) -> dict[int, dict]:
    """Per sentence length, the mean over its sentences of each figure (pauses: over those with one)."""
    out = {}
    for n in sorted({r["length"] for r in rows}):
        sel = [r for r in rows if r["length"] == n]
        out[n] = {k: float(np.nanmean([r[k] for r in sel])) if any(r[k] == r[k] for r in sel) else float("nan")
                  for k in FIGURES}
        out[n]["sentences"] = len(sel)
    return out

"""The acoustic models on voices that are not the speaker's (issue 45).

No tracked face exists for another voice, so what is scored is what a viewer checks first and what
the speaker's own voice gives: the articulation at phone centres (open vowels open, rounded vowels
round, bilabials close: :mod:`vsynth.aam.articulation`), each as a ratio to the same model's on
the speaker's own recordings of the same sentences, and the timing of mouth opening: for each vowel
after a consonant or a pause, when the inner-lip aperture passes half-way from its closure to its
opening, against the vowel's start in the phones force-aligned to that audio.

Conditions (each the test sentences):

- ``speaker``: the test recordings themselves (the figures the others are held to);
- ``shift-<f>``: the test recordings shifted in pitch and formants by the factor f, tempo kept
  (FFmpeg's ``asetrate``, ``aresample`` and ``atempo`` through PyAV: a WSOLA time stretch, not the
  resampling of the training copies); their phones are the recordings' own alignment;
- ``telephone``: the test recordings at 8 kHz (resampled down and back);
- ``espeak-<voice>[-p<pitch>]``: eSpeak NG reading each test transcript (a formant synthesiser,
  nobody's voice), its phones force-aligned to its audio by stage 1's aligner (wide beams for
  synthetic speech; eSpeak's own phoneme events where even those find no alignment, counted).

Where the time axis is the recording's (speaker, shift, telephone), the trajectories are also
scored against the tracked reference (correlation, as stage 12 scores)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsynth.data.ctm import Segment

VOWELS = {"aa", "ae", "ah", "ao", "aw", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"}
OPENING_BEFORE_S = 0.12  # the closure before a vowel is looked for this far before its start
MIN_OPENING = 0.04  # an opening smaller than this share of the mouth width is no gesture to time


@dataclass(frozen=True)
class Condition:
    name: str
    kind: str  # speaker | shift | telephone | espeak
    factor: float = 1.0
    voice: str = ""
    pitch: int = 50

    @property
    def same_time_axis(self) -> bool:
        return self.kind != "espeak"


def parse_conditions(text: str) -> list[Condition]:
    """``speaker shift-0.8 shift-1.25 telephone espeak-en-us espeak-en-us+f3 espeak-en-us-p80``."""
    out = []
    for item in text.split():
        if item == "speaker":
            out.append(Condition(item, "speaker"))
        elif item == "telephone":
            out.append(Condition(item, "telephone"))
        elif item.startswith("shift-"):
            out.append(Condition(item, "shift", float(item[6:])))
        elif item.startswith("espeak-"):
            voice, pitch = item[7:], 50
            if "-p" in voice and voice.rsplit("-p", 1)[1].isdigit():
                voice, p = voice.rsplit("-p", 1)
                pitch = int(p)
            out.append(Condition(item, "espeak", voice=voice, pitch=pitch))
        else:
            raise ValueError(f"unknown voice condition {item!r} (speaker, telephone, shift-<factor>, "
                             "espeak-<voice>[-p<pitch>])")
    if not any(c.kind == "speaker" for c in out):
        out.insert(0, Condition("speaker", "speaker"))
    return out


def ffmpeg_shift(samples: np.ndarray, rate: int, factor: float) -> np.ndarray:
    """Pitch and formants times ``factor``, tempo kept: FFmpeg's asetrate (rate x factor: all
    frequencies and the tempo up), aresample (back to ``rate``) and atempo (tempo / factor, WSOLA),
    through PyAV's filter graph. Same length as the input (cut or padded with zeros)."""
    import av

    x = np.asarray(samples, np.int16).reshape(1, -1)
    graph = av.filter.Graph()
    src = graph.add_abuffer(format="s16", sample_rate=rate, layout="mono", time_base=f"1/{rate}")
    chain = [src, graph.add("asetrate", f"{int(round(rate * factor))}"), graph.add("aresample", f"{rate}"),
             graph.add("atempo", f"{1.0 / factor:.6f}"),
             graph.add("aformat", f"sample_fmts=s16:sample_rates={rate}:channel_layouts=mono"),
             graph.add("abuffersink")]
    for a, b in zip(chain, chain[1:]):
        a.link_to(b)
    graph.configure()
    out = []
    step = 4096
    for i in range(0, x.shape[1], step):
        frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(x[:, i : i + step]), format="s16", layout="mono")
        frame.sample_rate = rate
        frame.pts = i
        graph.push(frame)
        out += _drain(graph)
    graph.push(None)
    out += _drain(graph)
    y = np.concatenate([o.to_ndarray().reshape(-1) for o in out]) if out else np.zeros(0, np.int16)
    n = x.shape[1]
    return np.pad(y[:n], (0, max(0, n - len(y)))).astype(np.int16)


def _drain(graph) -> list:
    import av

    frames = []
    while True:
        try:
            frames.append(graph.pull())
        except (av.error.BlockingIOError, av.error.EOFError):
            return frames


def telephone(samples: np.ndarray, rate: int) -> np.ndarray:
    """The recording as 8 kHz telephone audio heard again at ``rate`` (nothing above 4 kHz)."""
    from vsynth.media import resample_int16

    return resample_int16(resample_int16(np.asarray(samples, np.int16), rate, 8000), 8000, rate)[: len(samples)]


def opening_onsets(aperture: np.ndarray, width: np.ndarray, phones: list[Segment], rate: float) -> list[float]:
    """For each vowel after a consonant or a pause: the time (s) the aperture passes half-way from
    its least in the OPENING_BEFORE_S before the vowel's start (to 30 ms after) to its most within
    the vowel, minus the vowel's start; vowels whose opening is under MIN_OPENING of the mouth width
    are left out."""
    out = []
    n = len(aperture)
    for prev, seg in zip(phones, phones[1:]):
        if seg.symbol not in VOWELS or prev.symbol in VOWELS:
            continue
        a0 = max(0, int(np.floor((seg.start - OPENING_BEFORE_S) * rate)))
        a1 = min(n, int(np.ceil((seg.start + 0.03) * rate)) + 1)
        b0, b1 = max(0, int(np.floor(seg.start * rate))), min(n, int(np.ceil(seg.end * rate)) + 1)
        if a1 - a0 < 2 or b1 - b0 < 1:
            continue
        lo_k = a0 + int(np.argmin(aperture[a0:a1]))
        hi_k = b0 + int(np.argmax(aperture[b0:b1]))
        lo, hi = aperture[lo_k], aperture[hi_k]
        if hi_k <= lo_k or hi - lo < MIN_OPENING * float(np.mean(width[b0:b1])):
            continue
        half = lo + 0.5 * (hi - lo)
        seg_a = aperture[lo_k : hi_k + 1]
        j = int(np.argmax(seg_a >= half))
        # linear interpolation between the frames either side of the crossing
        if j > 0:
            f = (half - seg_a[j - 1]) / max(seg_a[j] - seg_a[j - 1], 1e-9)
            t = (lo_k + j - 1 + f + 0.5) / rate
        else:
            t = (lo_k + 0.5) / rate
        out.append(t - seg.start)
    return out


def onset_summary(offsets: list[float]) -> dict:
    d = np.asarray(offsets, float)
    if not d.size:
        return {"count": 0}
    return {"count": int(d.size), "mean_abs_ms": float(np.abs(d).mean() * 1000),
            "mean_signed_ms": float(d.mean() * 1000), "median_signed_ms": float(np.median(d) * 1000)}


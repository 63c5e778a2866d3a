"""Augmentation of the speaker's audio so that the acoustic model hears other voices (issue 45).

One speaker's recordings teach one voice. Each training utterance is copied ``copies`` times, each
copy through transforms drawn for it from a generator seeded by (seed, utterance, copy) alone, so
a copy is the same whatever else is dumped, in whatever order (deterministic given the seed):

- **speed** (Ko et al. 2015, Kaldi's 3-way speed perturbation): the signal resampled, tempo, pitch
  and formants together; the AAM targets are warped in time with it.
- **pitch and formant shift**: the signal resampled by a factor and its frames laid back on the
  original's time axis (frames ``factor`` hops apart), so tempo is kept and the targets are not
  warped: a higher or lower, shorter or longer vocal tract and glottis at once.
- **VTLP** (Jaitly & Hinton 2013): the mel filterbank warped (Kaldi's VTLN warp), formants alone.
- **noise**: white or pink noise at an SNR over the speech frames.
- **reverberation**: a synthetic room response (exponentially decaying noise of an RT60).
- **telephone band**: resampled to 8 kHz and back (nothing above 4 kHz).

Every transform's value is written beside the copy (``augment.tsv``), so a copy can be remade and
its effect looked at.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass
from fractions import Fraction

import numpy as np


@dataclass(frozen=True)
class Augmentation:
    """The transforms of one copy (identity values: no transform)."""

    speed: float = 1.0  # tempo factor (> 1: faster); the targets are warped by it
    shift: float = 1.0  # pitch and formant factor at the same tempo (> 1: higher)
    warp: float = 1.0  # VTLN warp of the mel banks
    snr_db: float = float("inf")  # noise at this SNR (inf: none)
    noise: str = "-"  # white | pink
    rt60: float = 0.0  # reverberation time, seconds (0: none)
    telephone: bool = False

    def row(self) -> str:
        d = asdict(self)
        return " ".join(f"{k}={v}" for k, v in d.items())

    @classmethod
    def parse(cls, text: str) -> Augmentation:
        types = {"speed": float, "shift": float, "warp": float, "snr_db": float, "noise": str, "rt60": float,
                 "telephone": lambda v: v == "True"}
        values = {}
        for part in text.split():
            k, _, v = part.partition("=")
            if k not in types:
                raise ValueError(f"unknown augmentation '{k}'")
            values[k] = types[k](v)
        return cls(**values)


def copy_rng(seed: int, utt: str, copy: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(utt.encode()), copy])


def draw(config, utt: str, copy: int) -> Augmentation:
    """The transforms of copy ``copy`` (1, 2, ...) of ``utt`` under an :class:`AcousticConfig`'s
    ranges and probabilities."""
    c = config
    rng = copy_rng(c.augment_seed, utt, copy)
    u = rng.random(8)
    speed = float(c.speeds[int(u[0] * len(c.speeds)) % len(c.speeds)]) if c.speeds else 1.0
    lo, hi = np.log(c.shift_range[0]), np.log(c.shift_range[1])
    shift = float(np.exp(lo + (hi - lo) * u[1])) if u[2] < c.shift_prob else 1.0
    warp = float(c.vtlp_range[0] + (c.vtlp_range[1] - c.vtlp_range[0]) * rng.random()) if u[3] < c.vtlp_prob else 1.0
    if u[4] < c.noise_prob:
        snr = float(c.snr_range[0] + (c.snr_range[1] - c.snr_range[0]) * rng.random())
        noise = "white" if rng.random() < 0.5 else "pink"
    else:
        snr, noise = float("inf"), "-"
    rt60 = float(c.rt60_range[0] + (c.rt60_range[1] - c.rt60_range[0]) * rng.random()) if u[5] < c.reverb_prob else 0.0
    return Augmentation(round(speed, 4), round(shift, 4), round(warp, 4), round(snr, 2), noise, round(rt60, 3),
                        bool(u[6] < c.telephone_prob))


def resample(x: np.ndarray, factor: float) -> np.ndarray:
    """The signal played ``factor`` times faster at the same sample rate (its length / factor),
    by polyphase filtering (scipy), the factor as a fraction of denominator at most 100."""
    from scipy.signal import resample_poly

    if abs(factor - 1.0) < 1e-9:
        return np.asarray(x, np.float64)
    f = Fraction(factor).limit_denominator(100)
    return resample_poly(np.asarray(x, np.float64), f.denominator, f.numerator)


def _noise(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    white = rng.standard_normal(n)
    if kind == "white":
        return white
    spec = np.fft.rfft(white)
    f = np.arange(len(spec), dtype=np.float64)
    f[0] = 1.0
    return np.fft.irfft(spec / np.sqrt(f), n)


def room_response(rt60: float, rate: int, rng: np.random.Generator) -> np.ndarray:
    """A synthetic room impulse response: the direct path, then Gaussian noise decaying by 60 dB
    over ``rt60`` seconds (Schroeder's model of a diffuse tail), energy of the tail equal to the
    direct path's."""
    n = max(int(rt60 * rate), 1)
    t = np.arange(n) / rate
    tail = rng.standard_normal(n) * np.exp(-6.9078 * t / rt60)
    tail[0] = 0.0
    tail /= max(np.sqrt(np.sum(tail**2)), 1e-12)
    h = tail * 0.7
    h[0] = 1.0
    return h


def apply(x: np.ndarray, aug: Augmentation, rate: int, rng: np.random.Generator) -> np.ndarray:
    """The copy's signal (float64, int16 scale) before the filterbank: speed and shift resample
    it (its frames must then be taken ``1 / shift`` hops apart), then the room, the band, the noise."""
    from scipy.signal import fftconvolve

    y = resample(x, aug.speed * aug.shift)
    if aug.rt60 > 0:
        level = np.sqrt(np.mean(y**2)) + 1e-9
        y = fftconvolve(y, room_response(aug.rt60, rate, rng))[: len(y)]
        y *= level / (np.sqrt(np.mean(y**2)) + 1e-9)
    if aug.telephone:
        y = resample(resample(y, 2.0), 0.5)[: len(y)]
    if np.isfinite(aug.snr_db):
        frames = y[: len(y) // 160 * 160].reshape(-1, 160) if len(y) >= 160 else y.reshape(1, -1)
        power = np.mean(frames**2, axis=1)
        speech = power[power >= np.percentile(power, 50)].mean() if len(power) else 0.0
        noise = _noise(aug.noise, len(y), rng)
        noise *= np.sqrt(speech / (np.mean(noise**2) + 1e-12) / 10 ** (aug.snr_db / 10))
        y = y + noise
    return np.clip(y, -32768, 32767)


def warp_targets(statics: np.ndarray, speed: float) -> np.ndarray:
    """The AAM trajectory (T, D) of a copy played ``speed`` times faster: frame n of the copy is
    the original's time (n + 0.5) * speed frames, linearly interpolated; round(T / speed) frames."""
    statics = np.asarray(statics, np.float64)
    if abs(speed - 1.0) < 1e-9:
        return statics.astype(np.float32)
    t = len(statics)
    n = max(int(round(t / speed)), 1)
    src = np.clip((np.arange(n) + 0.5) * speed - 0.5, 0, t - 1)
    lo = np.floor(src).astype(int)
    hi = np.minimum(lo + 1, t - 1)
    w = (src - lo)[:, None]
    return ((1 - w) * statics[lo] + w * statics[hi]).astype(np.float32)

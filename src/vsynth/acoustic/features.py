"""Acoustic features of any recording at the modelling rate: Kaldi's log-mel filterbank (issue 45).

The mel filterbank is kaldi-native-fbank's (k2-fsa, pinned in requirements.txt): Kaldi's
``compute-fbank-feats`` written as a small C++ library with Python bindings and no other
dependencies, the one sherpa and icefall stream with; it gives Kaldi's triangular mel banks,
vocal-tract-length warped where asked (``vtln_warp``, VTLP augmentation). The framing around it is
numpy, so that one function frames a whole file (:func:`fbank`) and an audio stream chunk by chunk
(:class:`OnlineFbank`) to the same values, and so that a frame's centre can sit anywhere
(``hop_scale``: the pitch and formant shift of augmentation).

Frame ``n`` is centred on ``(n + 0.5) / rate`` seconds, as the AAM track's frame ``n`` is
(:func:`vsynth.aam.track.upsample`): Kaldi's framing with ``snip_edges=false`` (25 ms povey
windows every 10 ms, DC removed, pre-emphasis 0.97, no dither: the features are deterministic), the
signal reflected at its ends (sample -1 is sample 0, as Kaldi reflects). ``tests/test_acoustic.py``
checks it against kaldi-native-fbank's own ``OnlineFbank`` and a pure tone's energies against a hand
computation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

EPS = float(np.finfo(np.float32).eps)  # Kaldi's log floor
SILENCE_DBFS = -60.0  # a recording whose loudest 25 ms stays below this holds no speech to animate


class AudioInputError(ValueError):
    """A recording the acoustic model cannot animate; the message names the file and why."""


@dataclass(frozen=True)
class FbankConfig:
    sample_rate: int = 16000
    num_bins: int = 40
    low_freq: float = 20.0
    high_freq: float = 0.0  # 0: the Nyquist frequency; negative: that far below it (Kaldi's rule)
    frame_length_ms: float = 25.0
    frame_shift_ms: float = 10.0
    preemph: float = 0.97

    @property
    def window(self) -> int:
        return int(round(self.sample_rate * self.frame_length_ms / 1000))

    @property
    def hop(self) -> float:
        return self.sample_rate * self.frame_shift_ms / 1000

    @property
    def rate(self) -> float:
        return 1000.0 / self.frame_shift_ms

    @property
    def fft_size(self) -> int:
        return 1 << (self.window - 1).bit_length()

    def num_frames(self, num_samples: int, hop_scale: float = 1.0) -> int:
        """Kaldi's count without snipped edges: round(samples / hop)."""
        return int((num_samples + self.hop * hop_scale / 2) // (self.hop * hop_scale))


@lru_cache(maxsize=64)
def _mel_matrix(config: FbankConfig, warp: float) -> np.ndarray:
    """Kaldi's mel banks (num_bins, fft_size / 2 + 1), VTLN-warped by ``warp``, from kaldi-native-fbank."""
    import kaldi_native_fbank as knf

    mel = knf.MelBanksOptions()
    mel.num_bins, mel.low_freq, mel.high_freq = config.num_bins, config.low_freq, config.high_freq
    frame = knf.FrameExtractionOptions()
    frame.samp_freq = config.sample_rate
    frame.frame_length_ms, frame.frame_shift_ms, frame.dither = config.frame_length_ms, config.frame_shift_ms, 0.0
    return np.asarray(knf.MelBanks(mel, frame, float(warp)).get_matrix(), np.float64)


@lru_cache(maxsize=8)
def _povey(n: int) -> np.ndarray:
    return (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / (n - 1))) ** 0.85


def _reflect(samples: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Samples at ``index``, the signal mirrored at both ends (Kaldi's rule without snipped edges)."""
    n = len(samples)
    index = np.where(index < 0, -index - 1, index)
    index = np.where(index >= n, 2 * n - 1 - index, index)
    return samples[np.clip(index, 0, n - 1)]


def frame_starts(num_frames: int, config: FbankConfig, hop_scale: float = 1.0, first: int = 0) -> np.ndarray:
    """The first sample of frames ``first .. first + num_frames - 1``: centred on (n + 0.5) hops."""
    n = np.arange(first, first + num_frames, dtype=np.float64)
    return np.round((n + 0.5) * config.hop * hop_scale - config.window / 2).astype(np.int64)


def _windows(x: np.ndarray, num_frames: int, config: FbankConfig, hop_scale: float = 1.0) -> np.ndarray:
    """The (num_frames, window) raw windows of a whole signal, its ends reflected."""
    starts = frame_starts(num_frames, config, hop_scale)
    return _reflect(x, starts[:, None] + np.arange(config.window)[None, :])


def power_frames(frames: np.ndarray, config: FbankConfig) -> np.ndarray:
    """Kaldi's per-frame processing of (T, window) raw frames to power spectra (T, fft / 2 + 1)."""
    x = frames.astype(np.float64)
    x = x - x.mean(axis=1, keepdims=True)
    x[:, 1:] -= config.preemph * x[:, :-1].copy()
    x[:, 0] -= config.preemph * x[:, 0]
    x *= _povey(config.window)
    spec = np.fft.rfft(x, n=config.fft_size, axis=1)
    return spec.real**2 + spec.imag**2


def log_mel(power: np.ndarray, config: FbankConfig, warp: float = 1.0) -> np.ndarray:
    return np.log(np.maximum(power @ _mel_matrix(config, warp).T, EPS)).astype(np.float32)


def fbank(
    samples: np.ndarray, config: FbankConfig = FbankConfig(), hop_scale: float = 1.0, warp: float = 1.0,
    num_frames: int | None = None,
) -> np.ndarray:
    """Log-mel energies (T, num_bins) of mono samples at ``config.sample_rate`` (int16 scale).
    ``hop_scale``: frames that many hops apart (the features of a resampled signal laid on the
    original's frames); ``warp``: the VTLN warp of the mel banks; ``num_frames``: that many frames
    (default Kaldi's count)."""
    x = np.asarray(samples, np.float64).reshape(-1)
    if len(x) == 0:
        raise AudioInputError("no samples")
    t = config.num_frames(len(x), hop_scale) if num_frames is None else int(num_frames)
    if t <= 0:
        raise AudioInputError(f"{len(x)} samples: shorter than one {config.frame_shift_ms:g} ms frame")
    frames = _windows(x, t, config, hop_scale)
    out = np.empty((t, config.num_bins), np.float32)
    for i in range(0, t, 4096):  # bounded memory on long files
        out[i : i + 4096] = log_mel(power_frames(frames[i : i + 4096], config), config, warp)
    return out


def frame_levels_dbfs(samples: np.ndarray, config: FbankConfig = FbankConfig()) -> np.ndarray:
    """Each frame's RMS level in dB relative to int16 full scale (dBFS)."""
    x = np.asarray(samples, np.float64).reshape(-1)
    frames = _windows(x, config.num_frames(len(x)), config)
    rms = np.sqrt(np.mean(frames**2, axis=1)) / 32768.0
    return 20 * np.log10(np.maximum(rms, 1e-10))


def deltas(x: np.ndarray, order: int = 2) -> np.ndarray:
    """Kaldi's ``add-deltas`` (window 2 each side, the ends replicated): (T, D) -> (T, (order+1) D)."""
    x = np.asarray(x, np.float32)
    parts, cur = [x], x
    denom = 2 * (1 + 4)
    for _ in range(order):
        p = np.concatenate([cur[:1], cur[:1], cur, cur[-1:], cur[-1:]])
        n = len(cur)
        cur = ((p[3 : 3 + n] - p[1 : 1 + n]) + 2 * (p[4 : 4 + n] - p[0:n])) / denom
        parts.append(cur.astype(np.float32))
    return np.hstack(parts)


def utterance_cmvn(x: np.ndarray, std_floor: float = 0.1) -> np.ndarray:
    """Per-utterance mean and variance normalisation (the offline model's)."""
    x = np.asarray(x, np.float64)
    return ((x - x.mean(0)) / np.maximum(x.std(0), std_floor)).astype(np.float32)


class CausalCmvn:
    """Normalisation that needs no future: frame t by the mean and variance of frames 0..t, started
    from a prior (the training set's, worth ``prior_frames`` frames) so the first frames are not
    divided by nothing (Kaldi's online CMVN with global stats). The live model trains on it."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, prior_frames: float = 100.0, std_floor: float = 0.1):
        self.n = float(prior_frames)
        self.sum = np.asarray(mean, np.float64) * self.n
        self.sumsq = (np.asarray(var, np.float64) + np.asarray(mean, np.float64) ** 2) * self.n
        self.floor = std_floor

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, np.float64)
        csum = self.sum + np.cumsum(x, axis=0)
        csq = self.sumsq + np.cumsum(x**2, axis=0)
        n = self.n + np.arange(1, len(x) + 1)[:, None]
        mean = csum / n
        std = np.sqrt(np.maximum(csq / n - mean**2, 0.0))
        if len(x):
            self.sum, self.sumsq, self.n = csum[-1], csq[-1], float(n[-1, 0])
        return ((x - mean) / np.maximum(std, self.floor)).astype(np.float32)


class OnlineFbank:
    """:func:`fbank` of a stream: :meth:`accept` takes samples as they come and returns the frames
    whose 25 ms window is in (frame n needs the samples up to 12.5 ms past its centre);
    :meth:`finish` the rest, the end reflected as :func:`fbank` reflects it. The frames equal
    :func:`fbank`'s of the whole signal (tests/test_acoustic.py); the buffer holds one window."""

    def __init__(self, config: FbankConfig = FbankConfig()):
        self.config = config
        self.buf = np.zeros(0, np.float64)
        self.offset = 0  # the stream's sample index of buf[0]
        self.emitted = 0  # frames given out
        self.total = 0  # samples taken

    def _frames(self, upto: int, end: int | None) -> np.ndarray:
        c = self.config
        if upto <= self.emitted:
            return np.zeros((0, c.num_bins), np.float32)
        starts = frame_starts(upto - self.emitted, c, first=self.emitted)
        index = starts[:, None] + np.arange(c.window)[None, :]
        index = np.where(index < 0, -index - 1, index)  # the start reflected
        if end is not None:  # the end reflected
            index = np.where(index >= end, 2 * end - 1 - index, index)
        frames = self.buf[np.clip(index - self.offset, 0, len(self.buf) - 1)]
        self.emitted = upto
        return log_mel(power_frames(frames, c), c)

    def accept(self, samples: np.ndarray) -> np.ndarray:
        c = self.config
        x = np.asarray(samples, np.float64).reshape(-1)
        self.buf = np.concatenate([self.buf, x])
        self.total += len(x)
        # frame n's window ends at start_n + window: the frames whose window is in
        ready = int(max(0, np.floor((self.total - c.window + c.window / 2) / c.hop - 0.5) + 1))
        while ready > self.emitted and frame_starts(1, c, first=ready - 1)[0] + c.window > self.total:
            ready -= 1
        while frame_starts(1, c, first=ready)[0] + c.window <= self.total:
            ready += 1
        out = self._frames(ready, None)
        start = int(frame_starts(1, c, first=self.emitted)[0])  # the next frame's first sample
        if start > self.offset:  # no later frame reads before it (only frame 0 reflects the start)
            self.buf = self.buf[start - self.offset :]
            self.offset = start
        return out

    def finish(self) -> np.ndarray:
        if self.total == 0:
            raise AudioInputError("no samples")
        return self._frames(self.config.num_frames(self.total), self.total)

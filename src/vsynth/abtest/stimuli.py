"""The viewing tests' stimuli: every video of a test (each system's, the real recording's, the
noisy intelligibility versions) re-encoded through one profile, so that nothing but the picture and
the sound tells them apart: the same frame size and rate, the same number of frames per sentence,
constant-bitrate H.264 (x264's ``nal-hrd=cbr`` with a 0.1 s buffer, which pads an easy picture with
filler to the rate) and AAC at a fixed rate. A synthesis and the real recording of one sentence
then differ in file size by a few dozen bytes (measured: 252,640 against 252,635 bytes for GRID's
s1-bbaz6p at 600 kbit/s, where the renderer's own files were 80,300 against 169,823), so the
attention check cannot be answered by size, duration or bitrate; the videos are named by their
SHA-256 on the server.

And the speech-in-noise test's noise: speech-shaped noise (white noise shaped by the long-term
average spectrum of the test's own recordings) or babble (several other sentences of the corpus
summed), mixed at a fixed SNR over the whole sentence and scaled to one level."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_path


@dataclass(frozen=True)
class Profile:
    width: int
    height: int
    frame_rate: float
    video_kbps: int = 600  # twice what GRID's real video needs at the renderer's CRF 18
    audio_kbps: int = 64
    sample_rate: int = 16000


@dataclass
class Clip:
    frames: list[np.ndarray]  # BGR uint8
    frame_rate: float
    audio: np.ndarray | None  # int16 mono
    sample_rate: int


def read_clip(path: str | os.PathLike, sample_rate: int = 16000, audio: str | os.PathLike | None = None) -> Clip:
    """Frames and mono int16 audio (at ``sample_rate``; from ``audio`` where given, else the
    video's own, else none) of a video; the error names the file."""
    import av

    from vsynth.media import MediaError, read_audio, read_video, stream_frame_rate

    path = str(path)
    frames = read_video(path)
    with av.open(path) as c:
        rate = stream_frame_rate(c.streams.video[0])
        has_audio = bool(c.streams.audio)
    samples = None
    if audio is not None:
        samples = read_audio(audio, sample_rate)
    elif has_audio:
        try:
            samples = read_audio(path, sample_rate)
        except MediaError:
            samples = None
    return Clip(frames, rate, samples, sample_rate)


def fit_frames(frames: list[np.ndarray], n: int, size: tuple[int, int]) -> list[np.ndarray]:
    """``n`` frames of ``size`` (width, height): resized where needed, the last held or cut."""
    import cv2

    w, h = size
    out = []
    for f in frames[:n]:
        if f.shape[:2] != (h, w):
            f = cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA)
        out.append(f)
    while len(out) < n:
        out.append(out[-1])
    return out


def fit_audio(audio: np.ndarray | None, rate: int, seconds: float, to_rate: int) -> np.ndarray:
    """Mono int16 audio of exactly ``seconds`` at ``to_rate`` (silence where there was none)."""
    from vsynth.media import resample_int16

    n = int(round(seconds * to_rate))
    if audio is None:
        return np.zeros(n, np.int16)
    if rate != to_rate:
        audio = resample_int16(np.asarray(audio, np.int16), rate, to_rate)
    out = np.zeros(n, np.int16)
    out[: min(n, len(audio))] = audio[:n]
    return out


def encode(path: str | os.PathLike, frames: list[np.ndarray], audio: np.ndarray, profile: Profile) -> None:
    """One stimulus (frames already of the profile's size), written atomically by the renderer's
    writer at the profile's constant bitrates."""
    from vsynth.aam.render import write_video

    write_video(
        path,
        frames,
        profile.frame_rate,
        np.asarray(audio, np.int16),
        profile.sample_rate,
        constant_kbps=profile.video_kbps,
        audio_kbps=profile.audio_kbps,
    )


def pad_to_same_size(paths: list[Path], block: int = 512) -> int:
    """Append an MP4 ``free`` box (ISO/IEC 14496-12 skips it) to each file so that all are the
    same size, the largest plus at least 8 bytes rounded up to ``block``; returns that size. The
    constant bitrate leaves a few dozen bytes between a sentence's stimuli at GRID's frame size,
    more for short or tiny clips (a first frame's buffer): the box makes them equal."""
    import struct

    sizes = [Path(p).stat().st_size for p in paths]
    target = -(-(max(sizes) + 8) // block) * block
    for p, n in zip(paths, sizes):
        if n == target:
            continue
        with atomic_path(p) as tmp:
            data = Path(p).read_bytes()
            Path(tmp).write_bytes(data + struct.pack(">I4s", target - n, b"free") + bytes(target - n - 8))
    return target


def profile_of(render: str | os.PathLike, video_kbps: int = 600) -> Profile:
    """The profile of a test: a render's frame size (made even) and rate, read from its header."""
    from vsynth.media import probe_video

    info = probe_video(render, decode=False)
    w, h = info.width, info.height
    return Profile(w + w % 2, h + h % 2, info.frame_rate, video_kbps)


# noise
def long_term_spectrum(signals: list[np.ndarray], n_fft: int = 512) -> np.ndarray:
    """The long-term average power spectrum (rfft bins) of int16 signals: Welch's average of
    Hann-windowed frames, half overlapping."""
    win = np.hanning(n_fft)
    total, count = np.zeros(n_fft // 2 + 1), 0
    for s in signals:
        x = np.asarray(s, np.float64) / 32768
        for i in range(0, len(x) - n_fft + 1, n_fft // 2):
            total += np.abs(np.fft.rfft(x[i : i + n_fft] * win)) ** 2
            count += 1
    if not count:
        raise ValueError("no recording is long enough to estimate the speech spectrum")
    return total / count


def speech_shaped_noise(spectrum: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples of Gaussian noise with the magnitude spectrum ``sqrt(spectrum)`` (random
    phases, one long FFT), unit RMS."""
    n_fft = 2 * (len(spectrum) - 1)
    m = max(n, n_fft)
    freqs = np.fft.rfftfreq(m)
    mag = np.sqrt(np.interp(freqs, np.fft.rfftfreq(n_fft), spectrum))
    phase = rng.uniform(0, 2 * np.pi, len(freqs))
    x = np.fft.irfft(mag * np.exp(1j * phase), m)[:n]
    return x / (np.sqrt(np.mean(x**2)) + 1e-12)


def babble(others: list[np.ndarray], n: int, rng: np.random.Generator, talkers: int = 6) -> np.ndarray:
    """``talkers`` other sentences, each at unit RMS and a random start, summed; unit RMS."""
    if len(others) < talkers:
        raise ValueError(f"babble of {talkers} talkers needs {talkers} other recordings, got {len(others)}")
    out = np.zeros(n)
    for k in rng.choice(len(others), talkers, replace=False):
        x = np.asarray(others[k], np.float64)
        x = x / (np.sqrt(np.mean(x**2)) + 1e-12)
        x = np.tile(x, int(np.ceil((n + len(x)) / len(x))))
        start = rng.integers(0, len(others[k]))
        out += x[start : start + n]
    return out / (np.sqrt(np.mean(out**2)) + 1e-12)


def active_rms(x: np.ndarray, rate: int, floor_db: float = 35.0) -> float:
    """RMS over the active part of a recording: 20 ms frames within ``floor_db`` of the loudest
    (a simple stand-in for ITU-T P.56's active level, so GRID's leading and trailing silence does
    not lower the speech level)."""
    x = np.asarray(x, np.float64)
    hop = max(1, rate // 50)
    frames = [x[i : i + hop] for i in range(0, len(x) - hop + 1, hop)] or [x]
    e = np.array([np.mean(f**2) for f in frames]) + 1e-20
    active = e[10 * np.log10(e) >= 10 * np.log10(e.max()) - floor_db]
    return float(np.sqrt(active.mean()))


def mix(speech: np.ndarray, noise: np.ndarray | None, snr_db: float | None, rate: int, level_dbfs: float = -26.0):
    """Speech plus noise at ``snr_db`` (active speech level against the noise's RMS; None: no
    noise), the mixture scaled so its RMS is ``level_dbfs`` (peaks limited to full scale): int16."""
    s = np.asarray(speech, np.float64)
    s = s / (active_rms(s, rate) + 1e-12)
    y = s.copy()
    if snr_db is not None:
        y = y + np.asarray(noise[: len(s)], np.float64) * 10 ** (-snr_db / 20)
    y = y * (10 ** (level_dbfs / 20) / (np.sqrt(np.mean(y**2)) + 1e-12))
    peak = np.abs(y).max()
    if peak > 0.99:
        y *= 0.99 / peak
    return np.round(y * 32767).astype(np.int16)


def measured_snr(speech: np.ndarray, mixture: np.ndarray, rate: int) -> float:
    """The SNR of a mixture made by ``mix`` (for tests): the speech's share found by least squares."""
    s = np.asarray(speech, np.float64)
    y = np.asarray(mixture, np.float64)
    g = float(np.dot(y, s) / np.dot(s, s))
    n = y - g * s
    return 20 * np.log10(active_rms(g * s, rate) / (np.sqrt(np.mean(n**2)) + 1e-12))


def write_stimuli(jobs: list[tuple[Path, list[np.ndarray], np.ndarray]], profile: Profile) -> None:
    """Encode (path, frames, audio) jobs, skipping a path that exists already (the packager writes
    each stimulus under a name of its inputs and settings, so an existing one is up to date)."""
    for path, frames, audio in jobs:
        if not Path(path).is_file():
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            encode(path, frames, audio, profile)

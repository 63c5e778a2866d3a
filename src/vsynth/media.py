"""Video and audio I/O through PyAV: probing, integrity checks, audio extraction to wav."""

from __future__ import annotations

import contextlib
import os
import struct
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_path


class MediaError(RuntimeError):
    """A video or audio file that cannot be used; the message names the file."""


@dataclass(frozen=True)
class VideoInfo:
    path: str
    num_frames: int  # frames actually decoded (or the container's count without decoding)
    stream_frames: int  # frames the container declares, 0 where unknown
    frame_rate: float
    width: int
    height: int
    has_audio: bool
    audio_rate: int | None


@contextlib.contextmanager
def _decoding(path: str, what: str):
    """Turn a missing file and PyAV's decoding errors into a MediaError that names the file."""
    import av

    if not os.path.isfile(path):
        raise MediaError(f"{path}: file does not exist")
    try:
        yield
    except MediaError:
        raise
    except (av.error.FFmpegError, UnicodeDecodeError, ValueError) as e:
        raise MediaError(f"{path}: cannot decode {what}: {e}") from e


def stream_frame_rate(stream) -> float:
    """Frame rate of a video stream. The container's nominal rate (r_frame_rate) comes first: the
    average rate is computed from timestamps, which some files get wrong (the shared GRID copies
    stamp every frame at 0, giving an "average" of 1875 fps)."""
    for rate in (stream.guessed_rate, stream.base_rate, stream.average_rate):
        if rate:
            return float(rate)
    return 0.0


def probe_video(path: str | os.PathLike, decode: bool = True) -> VideoInfo:
    """Open a video, check it has a video stream and (with ``decode``) decode every frame.

    Decoding finds truncated and corrupt files whose container still opens; the error names the file.
    """
    import av

    path = str(path)
    with _decoding(path, "video"), av.open(path) as container:
        if not container.streams.video:
            raise MediaError(f"{path}: no video stream")
        stream = container.streams.video[0]
        rate = stream_frame_rate(stream)
        if rate <= 0:
            raise MediaError(f"{path}: video stream has no frame rate")
        audio = container.streams.audio[0] if container.streams.audio else None
        num_frames = stream_frames = int(stream.frames or 0)
        if decode:
            num_frames = 0
            for _frame in container.decode(stream):
                num_frames += 1
        info = VideoInfo(
            path,
            num_frames,
            stream_frames,
            rate,
            stream.codec_context.width,
            stream.codec_context.height,
            audio is not None,
            audio.rate if audio is not None else None,
        )
    if decode and info.num_frames == 0:
        raise MediaError(f"{path}: no video frame could be decoded")
    return info


def _riff_data_shortfall(path: str) -> tuple[int, int] | None:
    """(declared, present) bytes of a RIFF wav's data chunk when the file holds fewer than its
    header declares (a truncated wav, which FFmpeg would read to its end without a word); None
    when complete, not a RIFF file, or streamed (size fields left at 0 or 0xFFFFFFFF)."""

    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
            return None
        while True:
            chunk = f.read(8)
            if len(chunk) < 8:
                return None
            cid, n = chunk[:4], struct.unpack("<I", chunk[4:])[0]
            if cid == b"data":
                present = size - f.tell()
                return (n, present) if n not in (0, 0xFFFFFFFF) and present < n else None
            f.seek(n + (n & 1), os.SEEK_CUR)


def _decode_audio(path: str | os.PathLike, sample_rate: int | None, mono: bool) -> tuple[np.ndarray, int]:
    """The first audio stream of a media file (any format FFmpeg reads) as int16 samples of shape
    (samples, channels) and its rate: resampled to ``sample_rate`` (None: the stream's own) and
    mixed down to mono, or else to at most two channels. A file that holds less audio than its header
    declares (a truncated wav, or a container whose stated duration the stream falls well short of)
    is an error that names it."""
    import av

    path = str(path)
    with _decoding(path, "audio"):
        short = _riff_data_shortfall(path)
        if short:
            raise MediaError(
                f"{path}: truncated: its header declares {short[0]} bytes of audio, the file holds {short[1]}"
            )
        with av.open(path) as container:
            if not container.streams.audio:
                raise MediaError(f"{path}: no audio stream")
            stream = container.streams.audio[0]
            declared = container.duration / 1e6 if container.duration else None
            channels = 1 if mono or stream.channels == 1 else 2
            rate = sample_rate or stream.rate
            resampler = av.AudioResampler(format="s16", layout="mono" if channels == 1 else "stereo", rate=rate)
            chunks = []
            for frame in container.decode(stream):
                for out in resampler.resample(frame):
                    chunks.append(out.to_ndarray().reshape(-1, channels))
            for out in resampler.resample(None):
                chunks.append(out.to_ndarray().reshape(-1, channels))
    if not chunks:
        raise MediaError(f"{path}: the audio stream holds no samples")
    samples = np.concatenate(chunks).astype(np.int16)
    got = len(samples) / rate
    if declared and got < 0.9 * declared - 0.1:
        raise MediaError(f"{path}: truncated: decoded {got:.2f} s of the {declared:.2f} s its container declares")
    return samples, rate


def read_audio(path: str | os.PathLike, sample_rate: int = 16000) -> np.ndarray:
    """Decode the first audio stream of a media file (any format FFmpeg reads) to mono int16 at
    ``sample_rate``, resampling and downmixing as needed; a truncated file is an error that names it
    (:func:`_decode_audio`)."""
    return _decode_audio(path, sample_rate, mono=True)[0][:, 0]


def read_audio_native(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """The first audio stream of a media file as it was recorded: its own sample rate and channels
    (more than two are mixed down to stereo), int16 samples of shape (samples, channels), and the
    rate. For muxing a recording into a video unchanged; the models read :func:`read_audio`'s 16 kHz
    mono."""
    return _decode_audio(path, None, mono=False)


def write_wav(path: str | os.PathLike, samples: np.ndarray, sample_rate: int) -> None:
    """Write mono int16 PCM atomically."""
    with atomic_path(path) as tmp:
        with wave.open(str(tmp), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(sample_rate)
            w.writeframes(np.asarray(samples, dtype=np.int16).tobytes())


def read_wav(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """Read a mono int16 wav; the error names the file."""
    path = Path(path)
    if not path.is_file():
        raise MediaError(f"{path}: file does not exist")
    try:
        with wave.open(str(path), "rb") as w:
            if w.getnchannels() != 1 or w.getsampwidth() != 2:
                raise MediaError(f"{path}: expected mono 16-bit PCM")
            data = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16)
            return data, w.getframerate()
    except (wave.Error, EOFError) as e:
        raise MediaError(f"{path}: not a valid wav file: {e}") from e


def read_video(path: str | os.PathLike) -> list[np.ndarray]:
    """Decode every frame of a video as BGR uint8 arrays; the error names the file."""
    import av

    path = str(path)
    with _decoding(path, "video"), av.open(path) as container:
        if not container.streams.video:
            raise MediaError(f"{path}: no video stream")
        frames = [f.to_ndarray(format="bgr24") for f in container.decode(container.streams.video[0])]
    if not frames:
        raise MediaError(f"{path}: no video frame could be decoded")
    return frames


def video_frame_rate(path: str | os.PathLike) -> float:
    import av

    with av.open(str(path)) as container:
        return stream_frame_rate(container.streams.video[0])


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a BGR (or grey) image as PNG, atomically; the error names the file."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise OSError(f"{path}: could not encode the image as PNG")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


def tile_grid(tiles: list[np.ndarray], columns: int, fill: int = 0) -> np.ndarray:
    """Equal-sized tiles in rows of ``columns``, the last row padded with ``fill``."""
    tiles = list(tiles)
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], fill))
    return np.vstack([np.hstack(tiles[i : i + columns]) for i in range(0, len(tiles), columns)])


def resample_int16(samples: np.ndarray, rate: int, to: int) -> np.ndarray:
    """int16 mono samples at ``to`` Hz (polyphase, as this module's decoder does); more channels are
    mixed down."""
    from math import gcd

    from scipy.signal import resample_poly

    x = np.asarray(samples, np.float64)
    if x.ndim > 1:
        x = x.mean(axis=1)
    if rate != to:
        g = gcd(rate, to)
        x = resample_poly(x, to // g, rate // g)
    return np.clip(np.round(x), -32768, 32767).astype(np.int16)

"""The acoustic model: the speaker's mouth from the sound itself, no phones (issue 45).

A sequence model of :mod:`vsynth.dnn.seq` (the sequence-models issue's best class, a BLSTM over
4-frame steps; a causal LSTM for the live variant) reads each frame's log-mel filterbank
(:mod:`vsynth.acoustic.features`, with deltas, normalised per utterance or causally) in place of
the contextual labels, and predicts the z-normalised static + delta + delta-delta AAM vector that
MLPG smooths, exactly as the label-driven systems do. Trained on the speaker's tracked AAM
trajectories, the clean recordings and ``copies`` augmented copies of each
(:mod:`vsynth.acoustic.augment`).

The live variant (``normalisation: causal``, ``bidirectional: false``) sees ``lookahead_ms`` of
the future: its input at frame t is the features of frame t + L (L = lookahead_ms at the modelling
rate), so its causal recurrence at t has heard up to t + L, and the streaming MLPG
(:class:`vsynth.mlpg.StreamingMLPG`) ``stream_ahead`` frames more; their sum is its look-ahead
(:attr:`AcousticConfig.total_lookahead_ms`), which a config may not take past 100 ms.

``conf/acoustic/*.yaml`` documents every setting; one file holds the features', the
augmentation's and the network's (:class:`vsynth.dnn.seqconfig.SeqConfig`) settings.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from vsynth.acoustic.features import (
    SILENCE_DBFS,
    AudioInputError,
    CausalCmvn,
    FbankConfig,
    deltas,
    fbank,
    frame_levels_dbfs,
    utterance_cmvn,
)
from vsynth.dnn.seqconfig import SeqConfig, load_seq_config
from vsynth.utils.config import ConfigError, load_dataclass, read_settings

SAMPLE_RATE = 16000  # the models' audio (vsynth.media.read_audio resamples any recording to it)
MAX_LOOKAHEAD_MS = 100.0  # the live variant's bound (issue 45)
STREAM_HOLD = 2  # frames the live variant's streaming MLPG holds at its open end (vsynth.mlpg.StreamingMLPG)
# The settings a feature dump depends on (stage 7; the rest are the model's own)
DUMP_SETTINGS = ("num_bins", "low_freq", "high_freq", "copies", "augment_seed", "speeds", "shift_prob",
                 "shift_range", "vtlp_prob", "vtlp_range", "noise_prob", "snr_range", "reverb_prob", "rt60_range",
                 "telephone_prob")


@dataclass
class AcousticConfig:
    RANGES = {
        "num_bins": "[8, 128]", "low_freq": "[0, inf)", "deltas": "[0, 2]", "lookahead_ms": "[0, inf)",
        "stream_ahead": "[0, 50]", "copies": "[0, 20]", "augment_seed": "[0, inf)", "speeds": "[0.5, 2]",
        "shift_prob": "[0, 1]", "shift_range": "[0.5, 2]", "vtlp_prob": "[0, 1]", "vtlp_range": "[0.7, 1.3]",
        "noise_prob": "[0, 1]", "snr_range": "[-10, 80]", "reverb_prob": "[0, 1]", "rt60_range": "[0.05, 2]",
        "telephone_prob": "[0, 1]", "max_seconds": "(0, inf)", "prior_frames": "(0, inf)",
        "phone_weight": "[0, inf)",
    }

    normalisation: str  # utterance (offline: per-utterance mean and variance) | causal (live)
    num_bins: int = 40
    low_freq: float = 20.0
    high_freq: float = 0.0
    deltas: int = 2
    lookahead_ms: float = 0.0  # causal models: the input shifted this far ahead of the output
    stream_ahead: int = 0  # causal models: frames the streaming MLPG waits for
    prior_frames: float = 100.0  # causal normalisation: the training statistics count as this many frames
    copies: int = 0
    augment_seed: int = 0
    speeds: list[float] = field(default_factory=lambda: [1.0])
    shift_prob: float = 0.0
    shift_range: list[float] = field(default_factory=lambda: [1.0, 1.0])
    vtlp_prob: float = 0.0
    vtlp_range: list[float] = field(default_factory=lambda: [1.0, 1.0])
    noise_prob: float = 0.0
    snr_range: list[float] = field(default_factory=lambda: [20.0, 20.0])
    reverb_prob: float = 0.0
    rt60_range: list[float] = field(default_factory=lambda: [0.3, 0.3])
    telephone_prob: float = 0.0
    max_seconds: float = 600.0  # offline: a longer recording is refused (the live variant streams any length)
    phone_weight: float = 0.0  # > 0: multi-task, a head predicting each frame's aligned phone, its loss so weighted

    def __post_init__(self):
        if self.normalisation not in ("utterance", "causal"):
            raise ValueError(f"setting 'normalisation' must be utterance or causal, got {self.normalisation!r}")
        for name in ("shift_range", "vtlp_range", "snr_range", "rt60_range"):
            v = getattr(self, name)
            if len(v) != 2 or v[0] > v[1]:
                raise ValueError(f"setting '{name}' must be [low, high], got {v}")
        if not self.speeds:
            raise ValueError("setting 'speeds' must list at least one factor (1.0: none)")

    def fbank(self, rate: float = 100.0) -> FbankConfig:
        """The filterbank at the modelling rate (a frame every 1000 / rate ms; 25 ms windows)."""
        return FbankConfig(num_bins=self.num_bins, low_freq=self.low_freq, high_freq=self.high_freq,
                           frame_shift_ms=1000.0 / rate)

    @property
    def input_dim(self) -> int:
        return self.num_bins * (self.deltas + 1)

    def shift_frames(self, rate: float) -> int:
        return int(round(self.lookahead_ms * rate / 1000.0))

    def total_lookahead_ms(self, network: SeqConfig, rate: float = 100.0) -> float:
        """The future a frame waits for: the input shift, the deltas' 2 frames an order, the
        steps' frames after the first, the streaming MLPG's frames (inf: a bidirectional network)."""
        if network.bidirectional or network.model != "rnn":
            return float("inf")
        frames = self.shift_frames(rate) + 2 * self.deltas + (network.frames_per_step - 1) + self.stream_ahead
        return frames * 1000.0 / rate


@dataclass
class AcousticSettings:
    path: str
    acoustic: AcousticConfig
    network: SeqConfig

    @property
    def live(self) -> bool:
        return self.acoustic.normalisation == "causal"


def load_acoustic_config(path: str | os.PathLike) -> AcousticSettings:
    """An acoustic model's settings file: the features' and augmentation's keys
    (:class:`AcousticConfig`), the rest the network's (:func:`load_seq_config`). A live
    variant must be causal and look ahead at most 100 ms; errors name the file and the key."""
    values = read_settings(path, ConfigError)
    mine = {f.name for f in fields(AcousticConfig)}
    acoustic = load_dataclass(AcousticConfig, path, values={k: v for k, v in values.items() if k in mine})
    network = load_seq_config(path, {k: v for k, v in values.items() if k not in mine})
    if network.model != "rnn":
        raise ConfigError(f"{path}: setting 'model': the acoustic model is a recurrent network (rnn), got "
                          f"{network.model!r}")
    if network.dv_weight:
        raise ConfigError(f"{path}: setting 'dv_weight': the acoustic model has no DV head (phone_weight: its "
                          "phone head)")
    if acoustic.phone_weight:  # the sequence model's second head, on the frames' phones instead of their DVs
        from dataclasses import replace

        network = replace(network, dv_weight=acoustic.phone_weight)
    if acoustic.normalisation == "causal":
        if network.bidirectional:
            raise ConfigError(f"{path}: setting 'bidirectional': a causal (live) model must be false")
        ahead = acoustic.total_lookahead_ms(network)
        if ahead > MAX_LOOKAHEAD_MS + 1e-9:
            raise ConfigError(
                f"{path}: a live model may look {MAX_LOOKAHEAD_MS:g} ms ahead at most; lookahead_ms "
                f"{acoustic.lookahead_ms:g} + deltas {acoustic.deltas} (2 frames each) + frames_per_step "
                f"{network.frames_per_step} + stream_ahead {acoustic.stream_ahead} make {ahead:g} ms")
    elif acoustic.lookahead_ms or acoustic.stream_ahead:
        raise ConfigError(f"{path}: settings 'lookahead_ms' and 'stream_ahead' go with normalisation causal")
    return AcousticSettings(str(path), acoustic, network)


def describe_acoustic(path) -> str:
    """One line of the results protocol: an acoustic model's features, augmentation and network."""
    from vsynth.dnn.seqconfig import describe

    s = load_acoustic_config(path)
    a = s.acoustic
    norm = ("per-utterance mean and variance" if a.normalisation == "utterance" else
            f"causal mean and variance (from the training set's, as {a.prior_frames:g} frames)")
    feats = f"{a.num_bins} log-mel bins" + (f" with {'deltas' if a.deltas == 1 else 'deltas and delta-deltas'}"
                                             if a.deltas else "") + f", {norm}"
    aug = f"{a.copies} augmented cop{'y' if a.copies == 1 else 'ies'} of each training recording" if a.copies else \
        "no augmentation"
    ahead = f", {a.total_lookahead_ms(s.network):g} ms of look-ahead" if s.live else ""
    return f"{feats}; {aug}; {describe(s.network)}{ahead}"


def acoustic_label(settings: AcousticSettings) -> str:
    """An acoustic model's network as the table of syntheses names it: ``blstm``, or the live
    variant's ``live-lstm-100ms`` (its look-ahead)."""
    from vsynth.dnn.seqconfig import model_tag

    tag = model_tag(settings.network)
    if settings.live:
        return f"live-{tag}-{settings.acoustic.total_lookahead_ms(settings.network):g}ms"
    return tag


def shifted(x: np.ndarray, frames: int) -> np.ndarray:
    """Frame t of the result is frame min(t + frames, T - 1) of ``x``: a causal model reading it
    at t has heard ``frames`` frames past t (the last frames repeat the end)."""
    if frames <= 0 or len(x) == 0:
        return x
    index = np.minimum(np.arange(len(x)) + frames, len(x) - 1)
    return x[index]


def model_inputs(logmel: np.ndarray, acoustic: AcousticConfig, stats: dict, rate: float = 100.0) -> np.ndarray:
    """The network's input frames from an utterance's log-mel frames: normalised (per utterance,
    or causally from the training statistics), with deltas, shifted by the look-ahead."""
    if acoustic.normalisation == "utterance":
        x = utterance_cmvn(logmel)
    else:
        x = CausalCmvn(stats["fbank_mean"], stats["fbank_var"], acoustic.prior_frames)(logmel)
    x = deltas(x, acoustic.deltas) if acoustic.deltas else x
    return shifted(x, acoustic.shift_frames(rate)).astype(np.float32)


def _refuse_long(where: str, seconds: float, acoustic: AcousticConfig) -> None:
    if seconds > acoustic.max_seconds:
        raise AudioInputError(
            f"{where}: {seconds / 60:.1f} minutes of audio; the offline acoustic model takes at most "
            f"{acoustic.max_seconds:g} s (max_seconds) in one piece: split it, or stream it through the live "
            "variant (vsynth lipsync --live), which takes any length")


def check_duration(path: str | os.PathLike, acoustic: AcousticConfig) -> float:
    """A recording's duration from its container (nothing decoded): one longer than the offline
    model's ``max_seconds`` is refused here, before hours of audio are read into memory."""
    import av

    from vsynth.media import MediaError

    try:
        with av.open(str(path)) as c:
            if not c.streams.audio:
                raise MediaError(f"{path}: no audio stream")
            s = c.streams.audio[0]
            seconds = (float(s.duration * s.time_base) if s.duration else c.duration / 1e6 if c.duration else 0.0)
    except av.error.FFmpegError as e:
        raise MediaError(f"{path}: cannot read audio: {e}") from None
    _refuse_long(str(path), seconds, acoustic)
    return seconds


def check_recording(samples: np.ndarray, rate: int, where: str, acoustic: AcousticConfig, log=None) -> dict:
    """What a recording is before it is animated, and the refusals: no samples, longer than
    ``max_seconds``, silent throughout (its loudest frame below -60 dBFS). Clipping and a band that
    stops at 4 kHz (telephone audio) are warned about (``log``) and animated: the training copies
    include the telephone band. Returns the facts (duration, peak, clipped share, bandwidth)."""
    x = np.asarray(samples).reshape(-1)
    if len(x) == 0:
        raise AudioInputError(f"{where}: no audio samples")
    seconds = len(x) / rate
    _refuse_long(where, seconds, acoustic)
    levels = frame_levels_dbfs(x, FbankConfig(sample_rate=rate)) if len(x) >= rate // 100 else np.array([-200.0])
    peak = float(levels.max())
    if peak < SILENCE_DBFS:
        raise AudioInputError(f"{where}: silent (its loudest 25 ms is at {peak:.0f} dBFS, below {SILENCE_DBFS:g}): "
                              "no speech to animate")
    clipped = float(np.mean(np.abs(x.astype(np.int32)) >= 32767))
    spec = np.abs(np.fft.rfft(x[: min(len(x), 30 * rate)].astype(np.float64))) ** 2
    freqs = np.fft.rfftfreq(min(len(x), 30 * rate), 1.0 / rate)
    # a band that stops at 4 kHz: 8 kHz audio resampled to 16 (the resampler's transition band leaves
    # about 1e-6 of the energy above 4.5 kHz; GRID's wideband recordings hold 2.6e-4 to 1e-2 there)
    above = float(spec[freqs > 4500].sum() / max(spec.sum(), 1e-12))
    facts = {"seconds": seconds, "peak_dbfs": peak, "clipped_share": clipped, "energy_above_4k5": above}
    if log is not None:
        if clipped > 0.001:
            log(f"{where}: {100 * clipped:.1f}% of the samples are clipped (at full scale): animated as it is")
        if above < 2e-5:
            log(f"{where}: no energy above 4.5 kHz (telephone or 8 kHz audio): animated; the model trained on "
                "telephone-band copies too, but it is less accurate there (docs/acoustic.md)")
    return facts


class AcousticModel:
    """A trained acoustic model (stage 8's ``exp/acoustic*``: best.pt, acoustic.json, stats.npz):
    :meth:`trajectory` maps 16 kHz samples to the AAM statics (T, D) at the modelling rate."""

    def __init__(self, exp_dir: str | os.PathLike):
        from vsynth.dnn.seqinfer import load_seq_trained

        d = Path(exp_dir)
        for f in ("best.pt", "acoustic.json", "stats.npz"):
            if not (d / f).is_file():
                raise FileNotFoundError(f"{d}/{f}: not a trained acoustic model (stage 8 writes it)")
        self.exp = d
        self.name = d.name.removeprefix("acoustic_")  # exp/acoustic_<name>, or a package's acoustic/<name>
        self.info = json.loads((d / "acoustic.json").read_text())
        self.acoustic = AcousticConfig(**self.info["acoustic"])
        with np.load(d / "stats.npz") as z:
            self.stats = {k: z[k] for k in z.files}
        self.rate = float(self.info["rate"])
        self.net_config = SeqConfig(**self.info["network"])
        out = len(self.stats["outputs_mean"])
        self.net = load_seq_trained(d / "best.pt", self.rate, 1, self.acoustic.input_dim, out)
        self.variances = self.stats["outputs_std"].astype(np.float64) ** 2

    @property
    def live(self) -> bool:
        return self.acoustic.normalisation == "causal"

    def means(self, logmel: np.ndarray) -> np.ndarray:
        """The de-normalised static + delta + delta-delta means (T, 3D) of log-mel frames."""
        x = model_inputs(logmel, self.acoustic, self.stats, self.rate)
        y = self.net(np.zeros((len(x), 0), np.int64), x)
        return y * self.stats["outputs_std"] + self.stats["outputs_mean"]

    def trajectory(self, samples: np.ndarray, num_frames: int | None = None, where: str = "the recording",
                   log=None) -> np.ndarray:
        """The AAM statics of a 16 kHz recording (int16 scale), ``num_frames`` frames (default one
        per 10 ms), by MLPG (the live variant: its streaming MLPG over the whole, the figures of
        the stream)."""
        from vsynth.mlpg import StreamingMLPG, mlpg

        check_recording(samples, SAMPLE_RATE, where, self.acoustic, log)
        logmel = fbank(samples, self.acoustic.fbank(self.rate), num_frames=num_frames)
        means = self.means(logmel)
        if self.live:
            stream = StreamingMLPG(self.variances, self.acoustic.stream_ahead, hold=STREAM_HOLD)
            return np.vstack([stream.push(means), stream.finish()])
        return mlpg(means, np.broadcast_to(self.variances, means.shape))


def write_info(out: Path, settings: AcousticSettings, rate: float, counts: dict) -> None:
    from vsynth.dnn.seqconfig import describe

    info = {
        "kind": "vsynth.acoustic",
        "config": settings.path,
        "acoustic": asdict(settings.acoustic),
        "network": asdict(settings.network),
        "describe": describe(settings.network),
        "rate": rate,
        "input_dim": settings.acoustic.input_dim,
        "lookahead_ms": None if not settings.live else settings.acoustic.total_lookahead_ms(settings.network, rate),
        **counts,
    }
    with open(out / "acoustic.json.tmp", "w") as f:
        json.dump(info, f, indent=1)
    os.replace(out / "acoustic.json.tmp", out / "acoustic.json")

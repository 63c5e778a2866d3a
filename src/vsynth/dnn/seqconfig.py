"""The sequence models' settings (:class:`SeqConfig`), without torch: the table of syntheses and
synthesis read them. The models themselves: :mod:`vsynth.dnn.seq`."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields

import numpy as np

from vsynth.utils.config import ConfigError, load_dataclass, read_settings

MODELS = ("ffn", "window", "rnn", "transformer")
LOSSES = ("mse", "mge")
# The settings only some models have; any other model's config naming one is an error.
MODEL_SETTINGS = {
    "ffn": {"hidden_layers"},
    "window": {"hidden_layers", "input_window_ms", "output_window_ms", "input_step_ms"},
    "rnn": {"layers", "cell", "bidirectional", "frames_per_step"},
    "transformer": {"layers", "heads", "ff_units", "causal", "frames_per_step"},
}
SPECIFIC = set().union(*MODEL_SETTINGS.values())


@dataclass
class SeqConfig:
    """A sequence model and its training (conf/dnn/<name>.yaml with a ``model`` key other than the
    seed's DNN; conf/dnn/bgru.yaml documents every value). Settings that do not apply to the model
    are errors; those that do and are not given take the defaults here."""

    RANGES = {
        "input_units": "[1, inf)", "hidden_units": "[1, inf)", "dropout": "[0, 1)", "learning_rate": "(0, inf)",
        "batch_utts": "[1, inf)", "max_epochs": "[1, inf)", "patience": "[1, inf)", "min_delta": "[0, inf)",
        "seed": "[0, inf)", "threads": "[1, inf)", "grad_clip": "[0, inf)", "mse_weight": "[0, inf)",
        "variance_weight": "[0, inf)", "hidden_layers": "[0, inf)", "layers": "[1, inf)", "heads": "[1, inf)",
        "ff_units": "[1, inf)", "input_window_ms": "[0, inf)", "output_window_ms": "[0, inf)",
        "weight_decay": "[0, inf)", "frames_per_step": "[1, inf)", "input_step_ms": "[0, inf)",
        "mse_epochs": "[0, inf)", "mge_learning_rate": "[0, inf)", "dv_weight": "[0, inf)",
    }

    model: str
    loss: str
    input_units: int
    hidden_units: int
    dropout: float
    learning_rate: float
    batch_utts: int
    max_epochs: int
    patience: int
    min_delta: float
    seed: int
    threads: int
    grad_clip: float = 1.0
    weight_decay: float = 0.0
    mse_weight: float = 0.0  # MGE: weight of the frame MSE on static + deltas beside the trajectory's error
    variance_weight: float = 0.0  # weight of the log variance ratio of each trajectory to the reference's
    dv_weight: float = 0.0  # > 0: multi-task, a DV head beside the AAM's, its cross-entropy weighted so
    mse_epochs: int = 0  # MGE: the first epochs train on the frame MSE, then MGE refines (Wu & Wang 2006)
    mge_learning_rate: float = 0.0  # MGE: the learning rate once it refines (0: learning_rate)
    hidden_layers: int = 2
    input_window_ms: float = 150.0
    output_window_ms: float = 50.0
    input_step_ms: float = 0.0  # the input window's taps this far apart (0: every frame)
    layers: int = 2
    cell: str = "gru"
    bidirectional: bool = True
    heads: int = 4
    ff_units: int = 512
    causal: bool = False
    frames_per_step: int = 1  # frames each step of the sequence reads and writes (Tacotron's reduction factor)
    closures: str = ""  # a closure filter's settings (conf/closures.yaml): fitted beside the network, applied
    # to its every synthesis (src/vsynth/aam/closures.py); "" for none. Not the network's: training ignores it

    def arch(self) -> dict:
        """What the checkpoint must match to be read as this model (the shapes' settings)."""
        keep = {"model", "input_units", "hidden_units"} | MODEL_SETTINGS[self.model]
        return {k: v for k, v in asdict(self).items() if k in keep}


def is_seq_config(path) -> bool:
    """Whether a network config is a sequence model's (a ``model`` key other than the seed's DNN)."""
    values = read_settings(path, ConfigError)
    return values.get("model", "dnn") != "dnn"


def load_seq_config(path: str | os.PathLike, values: dict | None = None) -> SeqConfig:
    """A sequence model's config; an unknown model, loss or cell, or a setting the model does not
    have, is a ConfigError naming the file and the key. ``values``: the network's settings already
    read from ``path`` (the acoustic model's file holds its features' settings beside them)."""
    values = read_settings(path, ConfigError) if values is None else values
    model = values.get("model")
    if model not in MODELS:
        raise ConfigError(f"{path}: setting 'model' must be one of dnn, {', '.join(MODELS)}, got {model!r}")
    config = load_dataclass(SeqConfig, path, values=values)  # types and ranges first, of every key given
    stray = sorted(k for k in values if k in SPECIFIC and k not in MODEL_SETTINGS[model])
    if stray:
        raise ConfigError(f"{path}: setting(s) {', '.join(stray)} do not apply to model '{model}'")
    if config.loss not in LOSSES:
        raise ConfigError(f"{path}: setting 'loss' must be one of {', '.join(LOSSES)}, got {config.loss!r}")
    if config.cell not in ("gru", "lstm"):
        raise ConfigError(f"{path}: setting 'cell' must be gru or lstm, got {config.cell!r}")
    if model == "transformer" and config.hidden_units % config.heads:
        raise ConfigError(
            f"{path}: setting 'heads' ({config.heads}) must divide hidden_units ({config.hidden_units})"
        )
    for key in ("mse_weight", "mse_epochs", "mge_learning_rate"):
        if config.loss == "mse" and getattr(config, key):
            raise ConfigError(f"{path}: setting '{key}' goes with loss mge (the loss mse is the frame MSE)")
    if config.dv_weight and model == "window":
        raise ConfigError(f"{path}: setting 'dv_weight': the sliding-window model has no DV head")
    if config.mse_epochs >= config.max_epochs:
        raise ConfigError(f"{path}: setting 'mse_epochs' ({config.mse_epochs}) leaves no MGE epoch of max_epochs "
                          f"({config.max_epochs})")
    return config


def frames_each_side(ms: float, rate: float) -> int:
    return int(round(ms * rate / 1000.0))


def window_taps(config: SeqConfig, rate: float) -> tuple[int, int]:
    """The sliding window's input taps at ``rate`` fps: (taps each side, frames between taps)."""
    step = max(frames_each_side(config.input_step_ms, rate), 1)
    return int(round(frames_each_side(config.input_window_ms, rate) / step)), step


def sinusoids(length: int, units: int) -> np.ndarray:
    """The sinusoidal positions of Vaswani et al. (2017), (length, units), float32."""
    pos = np.arange(length)[:, None]
    rates = np.exp(-math.log(10000.0) * (np.arange(0, units, 2) / units))
    out = np.zeros((length, units))
    out[:, 0::2] = np.sin(pos * rates)
    out[:, 1::2] = np.cos(pos * rates[: units // 2])
    return out.astype(np.float32)


def check_arch(recorded: dict, config: SeqConfig, where: str) -> None:
    """A checkpoint of one architecture is not read as another: the error names both."""
    expected = config.arch()
    if not isinstance(recorded, dict) or recorded.get("model") != expected["model"]:
        got = recorded.get("model") if isinstance(recorded, dict) else None
        raise ValueError(
            f"{where}: a checkpoint of model '{got or 'dnn'}', not of model '{expected['model']}' as the config says"
        )
    changed = sorted(k for k in expected if recorded.get(k) != expected[k])
    if changed:
        diffs = ", ".join(f"{k} {recorded.get(k)!r} (config: {expected[k]!r})" for k in changed)
        raise ValueError(f"{where}: a checkpoint of another {expected['model']} network: {diffs}")


def config_from_arch(arch: dict) -> SeqConfig:
    """A config with the shapes of a checkpoint's ``arch`` (training settings at placeholder values)."""
    names = {f.name for f in fields(SeqConfig)}
    base = {"loss": "mse", "dropout": 0.0, "learning_rate": 1e-3, "batch_utts": 1, "max_epochs": 1, "patience": 1,
            "min_delta": 0.0, "seed": 0, "threads": 1}
    return SeqConfig(**{**base, **{k: v for k, v in arch.items() if k in names}})


def model_tag(config: SeqConfig) -> str:
    """A short name of the model class and its loss, for the table of syntheses: e.g. ``blstm+mge``,
    ``transformer``, ``window``, ``ffn+mge``."""
    name = config.model
    if name == "rnn":
        name = ("b" if config.bidirectional else "") + config.cell
    elif name == "transformer" and config.causal:
        name = "causal-transformer"
    return name + ("+mge" if config.loss == "mge" else "")


def describe(config: SeqConfig) -> str:
    """One line of a results protocol: the network and its training."""
    c = config
    if c.model == "rnn":
        net = f"{c.layers} x {c.hidden_units} {c.cell.upper()}" + (" each way" if c.bidirectional else " (causal)")
    elif c.model == "transformer":
        net = (f"{c.layers}-layer Transformer encoder ({c.hidden_units} units, {c.heads} heads, feed-forward "
               f"{c.ff_units}{', causal' if c.causal else ''})")
    elif c.model == "window":
        net = (f"sliding window: {c.input_window_ms:g} ms each side in (taps every {c.input_step_ms:g} ms), "
               f"{c.output_window_ms:g} ms each side out, {c.hidden_layers} x {c.hidden_units} tanh")
    else:
        net = f"{c.hidden_layers} x {c.hidden_units} tanh after the first layer"
    stepped = c.model in ("rnn", "transformer") and c.frames_per_step > 1
    steps = f" over {c.frames_per_step}-frame steps" if stepped else ""
    if c.loss == "mge" and c.mse_epochs:
        loss = (f"frame MSE for {c.mse_epochs} epochs, then MGE at lr {c.mge_learning_rate or c.learning_rate:g}")
    else:
        loss = "MGE" if c.loss == "mge" else "frame MSE"
    extra = "".join(
        f", {name} {value:g}" for name, value in (("variance weight", c.variance_weight), ("DV weight", c.dv_weight))
        if value
    )
    closures = f"; bilabial closures committed after MLPG ({c.closures})" if c.closures else ""
    return (f"{net}{steps}, a {c.input_units}-unit tanh input layer, dropout {c.dropout:g}; {loss}{extra}; Adam lr "
            f"{c.learning_rate:g}, {c.batch_utts} utterances a batch, at most {c.max_epochs} epochs with early "
            f"stopping on dev (patience {c.patience}){closures}")

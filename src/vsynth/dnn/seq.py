"""Sequence models of AAM trajectories beyond the seed's frame-by-frame DNN (issue 40).

Every model reads an utterance's frames as its feature system gives them (the same sparse one-hot
positions and dense values as the DNN of :mod:`vsynth.dnn.model`: a system reads only the columns
its groups name) and predicts, per frame, the z-normalised static + delta + delta-delta AAM vector
that MLPG smooths. The first layer is the DNN's: a gather-and-sum of weight rows for the one-hot
part plus a linear layer for the dense part, then tanh (``input_units``). Then, by ``model``:

- ``ffn``: tanh hidden layers frame by frame (the seed's network, here trained by utterance so
  that its loss can be taken on the MLPG trajectory, :mod:`vsynth.dnn.mge`).
- ``window``: the sliding-window network of Taylor et al. (2017, "A deep learning approach for
  generalized speech animation"): a window of ``input_window_ms`` each side of the frame in (a
  convolution over the projected frames is exactly a layer over their concatenation), tanh hidden
  layers, a window of ``output_window_ms`` each side of the frame out, and the overlapping
  predictions of every frame averaged.
- ``rnn``: stacked recurrent layers (``cell`` gru or lstm), bidirectional (Fan et al. 2015) or,
  with ``bidirectional: false``, causal.
- ``transformer``: a pre-norm Transformer encoder with sinusoidal positions; ``causal: true``
  masks the future.

The two sequence encoders may step ``frames_per_step`` frames at a time (the reduction factor of
Tacotron, Wang et al. 2017): a step reads the concatenation of its frames' first-layer outputs and
predicts all of its frames, so the sequence is that many times shorter. GRID's video runs at 25 fps,
its AAM tracks at 100: four frames a step leave the recurrence one step per video frame.

Padded batches carry a mask (B, T); a padded frame is zero after the first layer and never reaches
a real frame (recurrences run on packed sequences, attention masks padded keys, the window models
see zeros past an utterance's ends as a single utterance does). :mod:`vsynth.dnn.seqinfer` runs
the same forward passes in numpy for synthesis.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from torch import nn

from vsynth.utils.config import ConfigError, load_dataclass, read_settings

MODELS = ("ffn", "window", "rnn", "transformer")
LOSSES = ("mse", "mge")
# The settings only some models have; any other model's config naming one is an error.
MODEL_SETTINGS = {
    "ffn": {"hidden_layers"},
    "window": {"hidden_layers", "input_window_ms", "output_window_ms"},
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
        "weight_decay": "[0, inf)", "frames_per_step": "[1, inf)",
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
    hidden_layers: int = 2
    input_window_ms: float = 150.0
    output_window_ms: float = 50.0
    layers: int = 2
    cell: str = "gru"
    bidirectional: bool = True
    heads: int = 4
    ff_units: int = 512
    causal: bool = False
    frames_per_step: int = 1  # frames each step of the sequence reads and writes (Tacotron's reduction factor)

    def arch(self) -> dict:
        """What the checkpoint must match to be read as this model (the shapes' settings)."""
        keep = {"model", "input_units", "hidden_units"} | MODEL_SETTINGS[self.model]
        return {k: v for k, v in asdict(self).items() if k in keep}


def is_seq_config(path) -> bool:
    """Whether a network config is a sequence model's (a ``model`` key other than the seed's DNN)."""
    values = read_settings(path, ConfigError)
    return values.get("model", "dnn") != "dnn"


def load_seq_config(path: str | os.PathLike) -> SeqConfig:
    """A sequence model's config; an unknown model, loss or cell, or a setting the model does not
    have, is a ConfigError naming the file and the key."""
    values = read_settings(path, ConfigError)
    model = values.get("model")
    if model not in MODELS:
        raise ConfigError(f"{path}: setting 'model' must be one of dnn, {', '.join(MODELS)}, got {model!r}")
    stray = sorted(k for k in values if k in SPECIFIC and k not in MODEL_SETTINGS[model])
    if stray:
        raise ConfigError(f"{path}: setting(s) {', '.join(stray)} do not apply to model '{model}'")
    config = load_dataclass(SeqConfig, path)
    if config.loss not in LOSSES:
        raise ConfigError(f"{path}: setting 'loss' must be one of {', '.join(LOSSES)}, got {config.loss!r}")
    if config.cell not in ("gru", "lstm"):
        raise ConfigError(f"{path}: setting 'cell' must be gru or lstm, got {config.cell!r}")
    if model == "transformer" and config.hidden_units % config.heads:
        raise ConfigError(
            f"{path}: setting 'heads' ({config.heads}) must divide hidden_units ({config.hidden_units})"
        )
    if config.loss == "mse" and config.mse_weight:
        raise ConfigError(f"{path}: setting 'mse_weight' goes with loss mge (the loss mse is the frame MSE)")
    return config


def frames_each_side(ms: float, rate: float) -> int:
    return int(round(ms * rate / 1000.0))


class FrameInput(nn.Module):
    """The DNN's first layer over a padded batch: tanh(sum of the one-hot positions' weight rows +
    a linear layer of the dense part), zero at padded frames."""

    def __init__(self, dim: int, dense_positions: np.ndarray, units: int):
        super().__init__()
        self.dim = dim
        self.register_buffer("dense_positions", torch.as_tensor(np.asarray(dense_positions), dtype=torch.long))
        self.bag = nn.EmbeddingBag(dim, units, mode="sum")
        self.dense = nn.Linear(len(dense_positions), units)
        with torch.no_grad():  # the scale of one nn.Linear over the whole dense input vector
            bound = 1.0 / math.sqrt(dim)
            self.bag.weight.uniform_(-bound, bound)
            self.dense.weight.uniform_(-bound, bound)
            self.dense.bias.uniform_(-bound, bound)

    def forward(self, active: torch.Tensor, dense: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        b, t, a = active.shape
        rows = self.bag(active.reshape(b * t, a)).reshape(b, t, -1) if a else 0.0
        return torch.tanh(rows + self.dense(dense)) * mask.unsqueeze(-1)


def sinusoids(length: int, units: int) -> np.ndarray:
    """The sinusoidal positions of Vaswani et al. (2017), (length, units), float32."""
    pos = np.arange(length)[:, None]
    rates = np.exp(-math.log(10000.0) * (np.arange(0, units, 2) / units))
    out = np.zeros((length, units))
    out[:, 0::2] = np.sin(pos * rates)
    out[:, 1::2] = np.cos(pos * rates[: units // 2])
    return out.astype(np.float32)


class EncoderLayer(nn.Module):
    """Pre-norm self-attention and feed-forward blocks (ReLU), written out so that the numpy forward
    pass mirrors it step by step."""

    def __init__(self, units: int, heads: int, ff_units: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.norm1 = nn.LayerNorm(units)
        self.qkv = nn.Linear(units, 3 * units)
        self.out = nn.Linear(units, units)
        self.norm2 = nn.LayerNorm(units)
        self.ff1 = nn.Linear(units, ff_units)
        self.ff2 = nn.Linear(ff_units, units)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        b, t, u = x.shape
        h = self.heads
        q, k, v = self.qkv(self.norm1(x)).reshape(b, t, 3, h, u // h).permute(2, 0, 3, 1, 4)
        att = torch.softmax(q @ k.transpose(-1, -2) / math.sqrt(u // h) + bias, dim=-1)
        y = (self.drop(att) @ v).transpose(1, 2).reshape(b, t, u)
        x = x + self.drop(self.out(y))
        return x + self.drop(self.ff2(self.drop(torch.relu(self.ff1(self.norm2(x))))))


class SeqModel(nn.Module):
    """One of :data:`MODELS` over padded batches: forward(active (B, T, A), dense (B, T, nd),
    mask (B, T)) -> (B, T, out_dim), zero at padded frames."""

    def __init__(self, config: SeqConfig, dim: int, dense_positions: np.ndarray, out_dim: int, rate: float):
        super().__init__()
        self.config = config
        self.out_dim = out_dim
        c = config
        self.input = FrameInput(dim, dense_positions, c.input_units)
        self.drop = nn.Dropout(c.dropout)
        if c.model == "ffn":
            sizes = [c.input_units] + [c.hidden_units] * c.hidden_layers
            self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
            last = sizes[-1]
        elif c.model == "window":
            self.reach_in = frames_each_side(c.input_window_ms, rate)
            self.reach_out = frames_each_side(c.output_window_ms, rate)
            width = 2 * self.reach_in + 1
            sizes = [c.hidden_units] * max(c.hidden_layers, 1)
            self.window_in = nn.Conv1d(c.input_units, sizes[0], width, padding=self.reach_in)
            self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
            last = sizes[-1]
            out_dim = out_dim * (2 * self.reach_out + 1)
        elif c.model == "rnn":
            kind = nn.GRU if c.cell == "gru" else nn.LSTM
            self.rnn = kind(c.input_units * c.frames_per_step, c.hidden_units, c.layers, batch_first=True,
                            bidirectional=c.bidirectional, dropout=c.dropout if c.layers > 1 else 0.0)
            last = c.hidden_units * (2 if c.bidirectional else 1)
        else:
            self.project = nn.Linear(c.input_units * c.frames_per_step, c.hidden_units)
            self.layers = nn.ModuleList(
                EncoderLayer(c.hidden_units, c.heads, c.ff_units, c.dropout) for _ in range(c.layers)
            )
            self.norm = nn.LayerNorm(c.hidden_units)
            last = c.hidden_units
        if c.model in ("rnn", "transformer"):
            out_dim = out_dim * c.frames_per_step
        self.output = nn.Linear(last, out_dim)

    def forward(self, active: torch.Tensor, dense: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        c = self.config
        m = mask.unsqueeze(-1)
        x = self.drop(self.input(active, dense, mask))
        if c.model == "ffn":
            for layer in self.hidden:
                x = self.drop(torch.tanh(layer(x)))
            return self.output(x) * m
        if c.model == "window":
            x = self.drop(torch.tanh(self.window_in(x.transpose(1, 2)).transpose(1, 2)))
            for layer in self.hidden:
                x = self.drop(torch.tanh(layer(x)))
            return overlap_average(self.output(x), mask, self.reach_out, self.out_dim)
        r = c.frames_per_step
        b, t = mask.shape
        steps = -(-t // r)
        if r > 1:  # the frames of a step side by side; the last step padded
            x = nn.functional.pad(x, (0, 0, 0, steps * r - t)).reshape(b, steps, r * x.shape[2])
            step_mask = nn.functional.pad(mask, (0, steps * r - t)).reshape(b, steps, r).amax(2)
        else:
            step_mask = mask
        if c.model == "rnn":
            lengths = step_mask.sum(1).long().cpu()
            packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False)
            y, _ = self.rnn(packed)
            y, _ = nn.utils.rnn.pad_packed_sequence(y, batch_first=True, total_length=steps)
            y = self.output(self.drop(y))
        else:
            x = self.project(x) + torch.from_numpy(sinusoids(steps, c.hidden_units))
            bias = torch.zeros(b, 1, steps, steps)
            bias = bias.masked_fill(~step_mask.bool()[:, None, None, :], float("-inf"))
            if c.causal:
                bias = bias.masked_fill(torch.ones(steps, steps, dtype=torch.bool).triu(1), float("-inf"))
            for layer in self.layers:
                x = layer(self.drop(x), bias)
            y = self.output(self.norm(x))
        return y.reshape(b, steps * r, self.out_dim)[:, :t] * m


def overlap_average(pred: torch.Tensor, mask: torch.Tensor, reach: int, out_dim: int) -> torch.Tensor:
    """Frame t of the output: the mean of the predictions made for it by the frames t - o of the
    utterance that reach it (pred (B, T, (2 reach + 1) out_dim), offsets -reach..reach)."""
    b, t, _ = pred.shape
    pred = pred.reshape(b, t, 2 * reach + 1, out_dim) * mask[:, :, None, None]
    total = torch.zeros(b, t, out_dim)
    count = torch.zeros(b, t, 1)
    m = mask.unsqueeze(-1)
    for k, o in enumerate(range(-reach, reach + 1)):
        # the prediction of frame s for frame s + o
        if o >= 0:
            total[:, o:] = total[:, o:] + pred[:, : t - o, k]
            count[:, o:] = count[:, o:] + m[:, : t - o]
        else:
            total[:, :o] = total[:, :o] + pred[:, -o:, k]
            count[:, :o] = count[:, :o] + m[:, -o:]
    return total / count.clamp(min=1.0) * m


def build_seq_model(config: SeqConfig, dim: int, dense_positions: np.ndarray, out_dim: int, rate: float) -> SeqModel:
    torch.manual_seed(config.seed)
    return SeqModel(config, dim, dense_positions, out_dim, rate)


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

"""Sequence models of AAM trajectories beyond the seed's frame-by-frame DNN (issue 40).

Every model reads an utterance's frames as its feature system gives them (the same sparse one-hot
positions and dense values as the DNN of :mod:`vsynth.dnn.model`: a system reads only the columns
its groups name) and predicts, per frame, the z-normalised static + delta + delta-delta AAM vector
that MLPG smooths. The first layer is the DNN's: a gather-and-sum of weight rows for the one-hot
part plus a linear layer for the dense part, then tanh (``input_units``). Then, by ``model``:

- ``ffn``: tanh hidden layers frame by frame (the seed's network, here trained by utterance so
  that its loss can be taken on the MLPG trajectory, :mod:`vsynth.dnn.mge`).
- ``window``: the sliding-window network of Taylor et al. (2017, "A deep learning approach for
  generalized speech animation"): a window of ``input_window_ms`` each side of the frame in, its
  taps ``input_step_ms`` apart (a dilated convolution over the projected frames is exactly a layer
  over the concatenation of the taps; Taylor et al. read 11 frames at 29.97 fps), tanh hidden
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

import numpy as np
import torch
from torch import nn

from vsynth.dnn.seqconfig import SeqConfig, frames_each_side, sinusoids, window_taps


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
    mask (B, T)) -> (B, T, out_dim), zero at padded frames.

    With ``dv_classes`` > 0 (a multi-task model, ``dv_weight`` > 0) a second linear head reads the
    same last hidden layer and predicts each frame's DV (class 0: none), which ``forward(...,
    with_dvs=True)`` returns beside the AAM outputs as logits (B, T, dv_classes)."""

    def __init__(
        self, config: SeqConfig, dim: int, dense_positions: np.ndarray, out_dim: int, rate: float, dv_classes: int = 0
    ):
        super().__init__()
        self.config = config
        self.out_dim = out_dim
        self.dv_classes = dv_classes
        c = config
        self.input = FrameInput(dim, dense_positions, c.input_units)
        self.drop = nn.Dropout(c.dropout)
        if c.model == "ffn":
            sizes = [c.input_units] + [c.hidden_units] * c.hidden_layers
            self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
            last = sizes[-1]
        elif c.model == "window":
            taps, step = window_taps(c, rate)
            self.reach_out = frames_each_side(c.output_window_ms, rate)
            sizes = [c.hidden_units] * max(c.hidden_layers, 1)
            self.window_in = nn.Conv1d(c.input_units, sizes[0], 2 * taps + 1, padding=taps * step, dilation=step)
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
        r = c.frames_per_step if c.model in ("rnn", "transformer") else 1
        if c.model in ("rnn", "transformer"):
            out_dim = out_dim * c.frames_per_step
        self.output = nn.Linear(last, out_dim)
        if dv_classes:
            self.dv_head = nn.Linear(last, dv_classes * r)

    def _heads(self, y: torch.Tensor, t: int, with_dvs: bool, per_step: int = 1):
        """The AAM outputs (and the DV logits) of the last hidden layer ``y`` (B, steps, H)."""
        b = y.shape[0]
        out = self.output(y).reshape(b, -1, self.out_dim)[:, :t]
        if not with_dvs:
            return out
        if not self.dv_classes:
            raise ValueError("this model has no DV head (dv_weight 0)")
        return out, self.dv_head(y).reshape(b, -1, self.dv_classes)[:, :t]

    def forward(self, active: torch.Tensor, dense: torch.Tensor, mask: torch.Tensor, with_dvs: bool = False):
        c = self.config
        m = mask.unsqueeze(-1)
        x = self.drop(self.input(active, dense, mask))
        if c.model == "ffn":
            for layer in self.hidden:
                x = self.drop(torch.tanh(layer(x)))
            heads = self._heads(x, x.shape[1], with_dvs)
            return (heads[0] * m, heads[1]) if with_dvs else heads * m
        if c.model == "window":
            if with_dvs:
                raise ValueError("the sliding-window model has no DV head")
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
            y = self.drop(y)
        else:
            x = self.project(x) + torch.from_numpy(sinusoids(steps, c.hidden_units))
            bias = torch.zeros(b, 1, steps, steps)
            bias = bias.masked_fill(~step_mask.bool()[:, None, None, :], float("-inf"))
            if c.causal:
                bias = bias.masked_fill(torch.ones(steps, steps, dtype=torch.bool).triu(1), float("-inf"))
            for layer in self.layers:
                x = layer(self.drop(x), bias)
            y = self.norm(x)
        heads = self._heads(y, t, with_dvs)
        return (heads[0] * m, heads[1]) if with_dvs else heads * m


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


def build_seq_model(
    config: SeqConfig, dim: int, dense_positions: np.ndarray, out_dim: int, rate: float, dv_classes: int = 0
) -> SeqModel:
    torch.manual_seed(config.seed)
    return SeqModel(config, dim, dense_positions, out_dim, rate, dv_classes)



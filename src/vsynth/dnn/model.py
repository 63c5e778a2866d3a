"""The feed-forward DNN of Thangthai et al. (2016), section 5: tanh hidden layers, dropout, a linear output.

The first layer is an exact sparse gather-and-sum: the one-hot part of the input is given as the
positions of its ones, and :class:`~vsynth.dnn.sparse.SparseBag` adds the matching weight rows,
which is exactly a linear layer over the one-hot vector (trained by the row-lazy but exact SGD of
:class:`~vsynth.dnn.sparse.LazySGD`); the dense part (acoustic classes and numerics) goes through an
ordinary linear layer. :meth:`DNN.dense_first_layer` gives the same network as one
nn.Linear over the full dense vector (for tests and the benchmark).
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit
from torch import nn

from vsynth.dnn.sparse import SparseBag

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _splitmix64(z):
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, boundscheck=False)
def _keep_mask(key, first, threshold, scale, out):
    """out[i] = scale where draw number first + i of stream ``key`` (24 bits, the resolution of a
    float32 uniform) is >= threshold, else 0: splitmix64 of a counter, so any slice of a stream can
    be drawn alone."""
    for i in range(out.size):
        z = _splitmix64(key + np.uint64(first + i) * _GOLDEN)
        out[i] = scale if (z >> np.uint64(40)) >= threshold else np.float32(0.0)


def _stream(*values: int) -> np.uint64:
    """A 64-bit stream key from integers (each mixed in with splitmix64)."""
    z = 0
    for v in values:
        z = int(_splitmix64(np.uint64((z + v * 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF)))
    return np.uint64(z)


class Dropout(nn.Module):
    """Inverted dropout as nn.Dropout, with its own counter-based generator: element i of a
    call's mask is kept where draw i of that call's stream is >= p. The streams follow from
    :meth:`seed` (its key, then one stream per call); torch's CPU generator (rand_like, bernoulli_)
    took a fifth of a whole training step of the default network.

    In data-parallel training ``rows`` = (lo, hi, n) says that ``x`` holds rows [lo, hi) of a
    global batch of n frames: the mask is that of the whole batch (the same draws as one process
    makes), of which the draws of rows [lo, hi) alone are made
    (:func:`vsynth.dnn.distributed.shard_dropout` sets it)."""

    def __init__(self, p: float):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout {p}: must be in [0, 1)")
        self.p = p
        self.rows: tuple[int, int, int] | None = None
        self.seed(0)

    def seed(self, key: int) -> None:
        """Start the masks afresh from ``key``: the same key, the same masks call after call."""
        self._key, self._calls = int(key), 0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        width = x[0].numel() if len(x) else 0
        lo = 0 if self.rows is None else self.rows[0]
        keep = np.empty(x.numel(), np.float32)
        _keep_mask(
            _stream(self._key, self._calls), lo * width, np.uint64(round(self.p * 2**24)),
            np.float32(1.0 / (1.0 - self.p)), keep,
        )
        self._calls += 1
        return x * torch.from_numpy(keep).view(x.shape)

    def extra_repr(self) -> str:
        return f"p={self.p}"


class DNN(nn.Module):
    def __init__(
        self,
        dim: int,
        dense_positions: np.ndarray,
        out_dim: int,
        hidden_layers: int = 3,
        hidden_units: int = 512,
        dropout: float = 0.5,
    ):
        super().__init__()
        self.dim = dim
        self.register_buffer("dense_positions", torch.as_tensor(np.asarray(dense_positions), dtype=torch.long))
        self.sparse = SparseBag(dim, hidden_units)
        self.dense = nn.Linear(len(dense_positions), hidden_units)
        layers: list[nn.Module] = [nn.Tanh(), Dropout(dropout)]
        for _ in range(hidden_layers - 1):
            layers += [nn.Linear(hidden_units, hidden_units), nn.Tanh(), Dropout(dropout)]
        layers.append(nn.Linear(hidden_units, out_dim))
        self.body = nn.Sequential(*layers)
        with torch.no_grad():  # the same initial scale as a dense nn.Linear over all inputs
            bound = 1.0 / np.sqrt(dim)
            self.sparse.weight.uniform_(-bound, bound)
            self.dense.weight.uniform_(-bound, bound)
            self.dense.bias.uniform_(-bound, bound)

    def seed_dropout(self, key: int) -> None:
        """Start every dropout layer's masks afresh from ``key`` (each layer its own stream)."""
        for i, m in enumerate(m for m in self.modules() if isinstance(m, Dropout)):
            m.seed(int(_stream(key, i)))

    def first_layer(self, active: torch.Tensor, dense: torch.Tensor) -> torch.Tensor:
        return self.sparse(active) + self.dense(dense)

    def forward(self, active: torch.Tensor, dense: torch.Tensor) -> torch.Tensor:
        return self.body(self.first_layer(active, dense))

    def dense_first_layer(self) -> nn.Linear:
        """The first layer as one nn.Linear over the dense input vector."""
        lin = nn.Linear(self.dim, self.sparse.weight.shape[1])
        with torch.no_grad():
            w = self.sparse.weight.detach().clone().T  # (H, dim)
            w[:, self.dense_positions] = self.dense.weight  # those rows of the bag are never gathered
            lin.weight.copy_(w)
            lin.bias.copy_(self.dense.bias)
        return lin

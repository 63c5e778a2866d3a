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
from torch import nn

from vsynth.dnn.sparse import SparseBag


class Dropout(nn.Module):
    """Inverted dropout as nn.Dropout, with the mask drawn as ``uniform >= p``: torch's CPU
    bernoulli_ takes a fifth of a whole training step of the default network.

    In data-parallel training ``rows`` = (lo, hi, n) says that ``x`` holds rows [lo, hi) of a
    global batch of n frames: the mask is drawn for all n (the same draws as one process makes) and
    its rows [lo, hi) are kept (:func:`vsynth.dnn.distributed.shard_dropout` sets it)."""

    def __init__(self, p: float):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout {p}: must be in [0, 1)")
        self.p = p
        self.rows: tuple[int, int, int] | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        if self.rows is None:
            uniform = torch.rand_like(x)
        else:
            lo, hi, n = self.rows
            uniform = torch.rand((n, *x.shape[1:]), dtype=x.dtype)[lo:hi]
        keep = (uniform >= self.p).to(x.dtype).mul_(1.0 / (1.0 - self.p))
        return x * keep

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

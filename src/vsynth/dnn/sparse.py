"""The sparse first layer and its exact, row-lazy SGD with momentum.

A frame's one-hot input is given as the positions of its ones (``active``, (B, K) ints), so the
first layer is a gather-and-sum of weight rows: exactly ``x @ W`` for the one-hot vector ``x``.

Training it with torch.optim.SGD (``buf = m * buf + g; w -= lr * buf``) would touch every row of
``W`` and of its momentum buffer at every step, although a batch's gradient is non-zero on the
rows the batch uses only. :class:`LazySGD` gives the same arithmetic while touching only those
rows: a row that got no gradient for ``n`` steps is brought up to date in closed form when it is
next used (or at :meth:`LazySGD.flush`)::

    w -= lr * m * (1 - m**n) / (1 - m) * buf;   buf *= m**n

The kernels are numba loops that walk the batch column by column: a column of ``active`` holds
one feature (one window position, say), whose rows lie together, so they stay in cache.
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit
from torch import nn


@njit(cache=True, boundscheck=False, fastmath=True, inline="always")
def _catch_up(weight, buf, last, r, t, lr, m):
    """Apply the zero-gradient steps last[r]+1 .. t to row r."""
    n = t - last[r]
    if n > 0:
        mn = m**n
        s = lr * m * (1.0 - mn) / (1.0 - m)
        w = weight[r]
        v = buf[r]
        for h in range(w.shape[0]):
            w[h] -= s * v[h]
            v[h] *= mn
        last[r] = t


@njit(cache=True, boundscheck=False, fastmath=True)
def _catch_up_and_gather_sum(weight, buf, last, t, active, out, lr, m):
    """Bring each row of the batch up to date with steps 1 .. t-1 and add it to its frame's sum."""
    batch, width = active.shape
    out[:] = 0.0
    for k in range(width):
        for b in range(batch):
            r = active[b, k]
            _catch_up(weight, buf, last, r, t - 1, lr, m)
            w = weight[r]
            o = out[b]
            for h in range(w.shape[0]):
                o[h] += w[h]


@njit(cache=True, boundscheck=False, fastmath=True)
def _step(weight, buf, last, t, active, grad, lr, m, touched, count, start, frames):
    """Step t on the rows of the batch (all up to date with step t - 1): buf = m * buf + (sum of
    the batch's gradients); w -= lr * buf.

    The batch's (frame, row) pairs are grouped by row first (a counting sort, in the order the
    batch lists them: column by column), so that each used row of the weight and of its momentum
    is read and written once, its gradients added while it sits in cache, in the same order as one
    pass over the batch would add them. ``count`` is zero on entry and on return; ``touched``,
    ``start`` and ``frames`` are scratch."""
    batch, width = active.shape
    n = 0
    for k in range(width):
        for b in range(batch):
            r = active[b, k]
            if count[r] == 0:
                touched[n] = r
                n += 1
            count[r] += 1
    pos = 0
    for i in range(n):
        r = touched[i]
        start[r] = pos
        pos += count[r]
        count[r] = 0
    for k in range(width):
        for b in range(batch):
            r = active[b, k]
            frames[start[r] + count[r]] = b
            count[r] += 1
    for i in range(n):
        r = touched[i]
        v = buf[r]
        w = weight[r]
        for h in range(v.shape[0]):
            v[h] *= m
        for j in range(start[r], start[r] + count[r]):
            g = grad[frames[j]]
            for h in range(v.shape[0]):
                v[h] += g[h]
        for h in range(w.shape[0]):
            w[h] -= lr * v[h]
        count[r] = 0
        last[r] = t


@njit(cache=True, boundscheck=False, fastmath=True)
def _catch_up_rows(weight, buf, last, t, active, lr, m):
    """Bring each row of the batch up to date with steps 1 .. t (rows already there are left)."""
    batch, width = active.shape
    for k in range(width):
        for b in range(batch):
            _catch_up(weight, buf, last, active[b, k], t, lr, m)


@njit(cache=True, boundscheck=False, fastmath=True)
def _flush(weight, buf, last, t, lr, m):
    for r in range(weight.shape[0]):
        _catch_up(weight, buf, last, r, t, lr, m)


class _LazyGatherSum(torch.autograd.Function):
    """Forward: catch up and gather-sum; backward: hand the output gradient to the optimiser
    (the weight's gradient is never materialised)."""

    @staticmethod
    def forward(ctx, weight, active, opt):
        active = np.ascontiguousarray(active.numpy())
        out = np.empty((active.shape[0], weight.shape[1]), np.float32)
        opt._forward(active, out)
        ctx.opt, ctx.active = opt, active
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, grad):
        ctx.opt._pending = (ctx.active, np.ascontiguousarray(grad.numpy(), dtype=np.float32))
        return None, None, None


class SparseBag(nn.Module):
    """A linear layer without bias over a one-hot vector of ``dim`` entries, given as its active
    positions. In training with a :class:`LazySGD` attached, that optimiser updates the weight
    from the backward pass (``weight.grad`` stays None); otherwise it is an ordinary
    EmbeddingBag(mode="sum") with dense autograd gradients."""

    def __init__(self, dim: int, out_dim: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(dim, out_dim))
        self.opt: LazySGD | None = None

    def forward(self, active: torch.Tensor) -> torch.Tensor:
        if self.opt is not None:
            if self.training:
                return _LazyGatherSum.apply(self.weight, active, self.opt)
            self.opt.flush()
        return nn.functional.embedding_bag(active, self.weight, mode="sum")


class LazySGD:
    """torch.optim.SGD(lr, momentum) for the weight of a :class:`SparseBag`, row by row.

    Use: ``loss.backward(); lazy.step()`` after each batch; :meth:`flush` brings every row up to
    date (forward passes outside training flush by themselves). :meth:`state_dict` holds the
    momentum buffer as torch.optim.SGD's would be, so a run resumes exactly.
    """

    def __init__(self, bag: SparseBag, lr: float, momentum: float):
        self.bag, self.lr, self.momentum = bag, float(lr), float(momentum)
        bag.opt = self
        self.weight = bag.weight.detach().numpy()  # shares memory with the parameter
        self.buf = np.zeros_like(self.weight)
        self.last = np.zeros(len(self.weight), np.int64)  # the step each row is up to date with
        self.t = 0  # steps taken
        self._pending = None
        # Scratch of the step's grouping by row (_step): a count per row (kept at zero between steps)
        self._count = np.zeros(len(self.weight), np.int64)
        self._start = np.zeros(len(self.weight), np.int64)
        self._touched = self._frames = np.empty(0, np.int64)

    def _forward(self, active: np.ndarray, out: np.ndarray) -> None:
        _catch_up_and_gather_sum(self.weight, self.buf, self.last, self.t + 1, active, out, self.lr, self.momentum)

    def step(self, world=None, batch: int = 0) -> None:
        """Step on the last backward pass's rows. In data-parallel training (``world``, a
        :class:`vsynth.dnn.distributed.World`, and the global ``batch`` size) the rows of every
        process's share are gathered and the step is the whole global batch's, the same in every
        process: its rows are first brought up to date (each process's forward did so for its own
        share only), then stepped in the order one process would step them."""
        if self._pending is None:
            raise RuntimeError("LazySGD.step() without a training forward and backward pass of its layer")
        active, grad = self._pending
        self._pending = None
        if world is not None:
            active, grad = world.gather_rows(batch, active, grad)
            _catch_up_rows(self.weight, self.buf, self.last, self.t, active, self.lr, self.momentum)
        self.t += 1
        if len(self._frames) < active.size:
            self._touched = np.empty(active.size, np.int64)
            self._frames = np.empty(active.size, np.int64)
        _step(self.weight, self.buf, self.last, self.t, active, grad, self.lr, self.momentum, self._touched,
              self._count, self._start, self._frames)

    def flush(self) -> None:
        _flush(self.weight, self.buf, self.last, self.t, self.lr, self.momentum)

    def state_dict(self) -> dict:
        self.flush()
        return {"momentum_buffer": torch.from_numpy(self.buf.copy()), "step": self.t}

    def load_state_dict(self, state: dict) -> None:
        buf = np.asarray(state["momentum_buffer"].numpy(), np.float32)
        if buf.shape != self.buf.shape:
            raise ValueError(f"momentum buffer of shape {buf.shape}, the layer's weight is {self.buf.shape}")
        self.buf[:] = buf
        self.t = int(state["step"])
        self.last[:] = self.t

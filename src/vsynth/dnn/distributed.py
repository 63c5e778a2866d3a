"""Data-parallel training of stage 8 over processes started by torchrun (DistributedDataParallel).

Every process holds the whole training set, the same model and the same shuffle. A global batch
of ``batch_size`` frames is split into contiguous shares, one per process (sizes differ by at
most one); each process runs its share forward and backward, and then:

- the dense parameters' gradients are summed over the processes by DDP (a comm hook that sums
  rather than averages: every process's loss is already its share of the global batch's mean);
- the sparse first layer's gradient rows (the active positions and output gradients of each
  share) are gathered in process order, so that every process applies the row-lazy SGD step of
  the whole global batch, exactly as one process would (:meth:`LazySGD.step`);
- the dropout masks are drawn for the whole global batch from the same seed in every process, and
  each process takes the rows of its share (:func:`shard_dropout`).

So N processes train the same network as one process with the same global batch. What differs is
floating-point rounding only: the gradients of two halves are summed instead of one batch's, and
the losses are summed over the processes. The trainer is CPU-only (the sparse layer's kernels are
numba loops over numpy arrays), so the backend is gloo.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    """This process's place among ``size`` training processes."""

    rank: int
    size: int

    def bounds(self, n: int, rank: int | None = None) -> tuple[int, int]:
        """The rows [lo, hi) of a global batch of ``n`` frames that process ``rank`` (default:
        this one) takes: contiguous shares in process order, as numpy.array_split makes them."""
        r = self.rank if rank is None else rank
        q, extra = divmod(n, self.size)
        lo = r * q + min(r, extra)
        return lo, lo + q + (r < extra)

    def gather_rows(self, n: int, *arrays: np.ndarray) -> list[np.ndarray]:
        """Each array's rows from every process, concatenated in process order: the arrays of the
        whole global batch of ``n`` frames (each process holds its share's rows). One all_gather
        moves them all, each row's arrays side by side as 4-byte words (bits unchanged)."""
        sizes = [hi - lo for lo, hi in (self.bounds(n, r) for r in range(self.size))]
        rows = sizes[self.rank]
        words = [np.ascontiguousarray(a).reshape(rows, int(np.prod(a.shape[1:]))).view(np.float32) for a in arrays]
        widths = [w.shape[1] for w in words]
        packed = torch.zeros((max(sizes), sum(widths)), dtype=torch.float32)
        if rows:
            packed[:rows] = torch.from_numpy(np.concatenate(words, axis=1))
        parts = [torch.empty_like(packed) for _ in range(self.size)]
        dist.all_gather(parts, packed)
        whole = np.concatenate([p[:k].numpy() for p, k in zip(parts, sizes)])
        out, col = [], 0
        for a, w in zip(arrays, widths):
            block = np.ascontiguousarray(whole[:, col : col + w]).view(a.dtype)
            out.append(block.reshape(len(whole), *a.shape[1:]))
            col += w
        return out

    def sum(self, value: float) -> float:
        """A float summed over the processes (in float64)."""
        t = torch.tensor([value], dtype=torch.float64)
        dist.all_reduce(t)
        return float(t[0])

    def broadcast(self, obj):
        """Process 0's ``obj``, in every process."""
        box = [obj]
        dist.broadcast_object_list(box, src=0)
        return box[0]

    def barrier(self) -> None:
        dist.barrier()


def init_from_env() -> World | None:
    """The world of a process that torchrun started (WORLD_SIZE > 1), its process group joined;
    None for a plain single-process run."""
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1:
        return None
    if not dist.is_initialized():
        dist.init_process_group(backend="gloo")
    return World(dist.get_rank(), dist.get_world_size())


def shutdown(finished: bool = False) -> None:
    """Leave the process group. ``finished``: every process got here at the end of the same run, so
    they first meet at a barrier: none then tears its connections down while a peer's last
    collective is still in flight (gloo aborted a process at exit, "terminate called without an
    active exception", in about one of seven two-process runs of tests/test_ddp.py under load).
    After a failure there is no barrier (the peers may never come)."""
    if dist.is_initialized():
        if finished:
            dist.barrier()
        dist.destroy_process_group()


def leave(rc: int, world: World | None) -> int:
    """The end of a process: a plain run returns ``rc``; a torchrun process that finished its run
    and left the group exits here with ``rc``, its output flushed, without the interpreter's
    finalisation. There gloo's worker threads may still hold DDP's last work objects, whose tensors
    need the interpreter being torn down: one process in about twelve two-process runs of
    tests/ddp_worker.py under load aborted at exit ("terminate called without an active
    exception", SIGABRT) after every file of the run was written, even after the barrier and
    ``destroy_process_group`` of :func:`shutdown`; torchrun then failed the run. Every output is
    written and closed (atomic replaces) before this point; only buffered stdout and stderr are
    left, and they are flushed."""
    if world is None:
        return rc
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


def _sum_hook(_state, bucket):
    """DDP comm hook: sum the bucket's gradients over the processes (DDP's default averages)."""
    return dist.all_reduce(bucket.buffer(), async_op=True).get_future().then(lambda fut: fut.value()[0])


def wrap(model: torch.nn.Module) -> torch.nn.Module:
    """The model in DistributedDataParallel, its dense gradients summed over the processes. The
    sparse first layer's weight is left to :class:`LazySGD` (it never gets a dense gradient)."""
    from torch.nn.parallel import DistributedDataParallel

    DistributedDataParallel._set_params_and_buffers_to_ignore_for_model(model, ["sparse.weight", "dense_positions"])
    ddp = DistributedDataParallel(model)  # its one buffer (dense_positions) is ignored too: nothing to sync
    ddp.register_comm_hook(None, _sum_hook)
    return ddp


def shard_dropout(model: torch.nn.Module, rows: tuple[int, int, int] | None) -> None:
    """Make every dropout layer of ``model`` draw its mask for a global batch of ``n`` frames and
    keep the rows [lo, hi) (``rows`` = (lo, hi, n)); None: the mask of the batch it is given."""
    from vsynth.dnn.model import Dropout

    for m in model.modules():
        if isinstance(m, Dropout):
            m.rows = rows

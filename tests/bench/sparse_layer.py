"""Benchmark (not a test): training frames/s of the sparse first layer (gather-and-sum over the
active one-hot positions, row-lazy exact SGD with momentum) against the dense one-hot formulation
(one nn.Linear over the full input vector, torch.optim.SGD) of the same network, on the same
batches, in one run, on one thread.

  python tests/bench/sparse_layer.py [--dump dump/train --stats dump/stats.npz] [--hidden 256] [--steps 300]

With --dump it uses the first 200 utterances of a stage-7 archive (system PH+DV), otherwise frames
made up with the same shape. Besides frames/s it prints how many weight rows a batch uses: exact
SGD with momentum must rewrite at least those rows at every step, which bounds the speed-up.
"""

import argparse
import copy
import time

import numpy as np
import torch
from numba import njit

from vsynth.dnn.model import DNN
from vsynth.dnn.systems import dense_positions, system_groups
from vsynth.dnn.train import optimisers
from vsynth.features.frames import Compact, active_indices, dimension

SYSTEM = system_groups("conf/features", "PHDV")
GROUPS, WINDOW = SYSTEM.groups, SYSTEM.window(100.0)  # the shipped 160 ms at the default 100 fps
NUM_DVS, BATCH, OUT = 160, 100, 90


def made_up_frames(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    ids = np.zeros((n, 12), np.int32)
    ids[:, 0] = np.repeat(rng.integers(0, 41, n // 8 + 1), 8)[:n]
    ids[:, 6] = np.repeat(rng.integers(1, NUM_DVS + 1, n // 14 + 1), 14)[:n]
    ids[:, 1:6] = rng.integers(0, 41, (n, 5))
    ids[:, 7:12] = rng.integers(0, NUM_DVS + 1, (n, 5))
    act, dense, _ = active_indices(Compact(ids, rng.normal(size=(n, 28)).astype(np.float32)), GROUPS, NUM_DVS, WINDOW)
    return act, dense


def archive_frames(dump: str, stats: str) -> tuple[np.ndarray, np.ndarray]:
    import kaldiio

    from vsynth.dnn.data import load_frames, load_stats

    utts = sorted(kaldiio.load_scp(f"{dump}/ids.scp"))[:200]
    fs = load_frames(dump, SYSTEM, NUM_DVS, load_stats(stats), utts)
    return fs.active, fs.dense


@njit(cache=True)
def touch_rows(weight, buf, rows, a):
    """The least any exact SGD with momentum must do per batch: read and rewrite the used rows of
    the weight and of its momentum once."""
    for r in rows:
        w = weight[r]
        v = buf[r]
        for h in range(w.shape[0]):
            v[h] *= a
            w[h] -= a * v[h]


@njit(cache=True)
def touch_rows_with_gradients(weight, buf, rows, starts, frames, grad, a):
    """touch_rows with what the backward pass must add as well: each used row's momentum takes the
    gradients of the frames that use it (``frames[starts[i]:starts[i + 1]]`` for ``rows[i]``, grouped
    before the clock starts) in the same rewrite."""
    for i in range(len(rows)):
        w = weight[rows[i]]
        v = buf[rows[i]]
        for h in range(w.shape[0]):
            v[h] *= a
        for j in range(starts[i], starts[i + 1]):
            g = grad[frames[j]]
            for h in range(w.shape[0]):
                v[h] += g[h]
        for h in range(w.shape[0]):
            w[h] -= a * v[h]


def grouped(active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, starts, frames): the batch's distinct rows and, per row, the frames that use it."""
    flat = active.T.ravel()  # column by column, as the layer walks the batch
    frame = np.tile(np.arange(active.shape[0]), active.shape[1])
    order = np.argsort(flat, kind="stable")
    rows, counts = np.unique(flat[order], return_counts=True)
    return rows, np.concatenate([[0], np.cumsum(counts)]), frame[order]


def timed(step, steps: int) -> float:
    """Frames/s of step(i) over batches 0..steps-1 (after two warm-up batches, not counted)."""
    step(0)
    step(1)
    t0 = time.perf_counter()
    for i in range(2, steps + 2):
        step(i)
    return steps * BATCH / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dump", help="a stage-7 archive dir (ids.scp, numerics.scp, outputs.scp)")
    ap.add_argument("--stats", default="dump/stats.npz")
    ap.add_argument("--hidden", type=int, default=256)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    torch.set_num_threads(1)
    n = BATCH * (args.steps + 2)
    act, dense = archive_frames(args.dump, args.stats) if args.dump else made_up_frames(n)
    order = np.random.default_rng(1).permutation(len(act))[:n]
    act, dense = act[np.resize(order, n)], dense[np.resize(order, n)]
    dim = dimension(GROUPS, NUM_DVS, WINDOW)
    pos = dense_positions(GROUPS, NUM_DVS, WINDOW)
    x = np.zeros((n, dim), np.float32)  # the dense one-hot formulation of the same inputs
    np.put_along_axis(x, act, 1.0, axis=1)
    x[:, pos] = dense
    rng = np.random.default_rng(2)
    y = torch.from_numpy(rng.normal(size=(n, OUT)).astype(np.float32))
    upstream = torch.from_numpy(rng.normal(0, 0.01, (n, args.hidden)).astype(np.float32))
    act_t, dense_t, x_t = torch.from_numpy(act), torch.from_numpy(dense), torch.from_numpy(x)
    batch = [slice(i * BATCH, (i + 1) * BATCH) for i in range(args.steps + 2)]
    rows = [len(np.unique(act[s])) for s in batch]

    def make(hidden_layers: int):
        torch.manual_seed(0)
        sparse = DNN(dim, pos, OUT, hidden_layers, args.hidden, 0.5)
        dense_net = torch.nn.Sequential(sparse.dense_first_layer(), *copy.deepcopy(sparse.body))
        opt, lazy = optimisers(sparse, 0.1, 0.9)
        dense_opt = torch.optim.SGD(dense_net.parameters(), lr=0.1, momentum=0.9)
        return sparse, opt, lazy, dense_net, dense_opt

    # 1. The first layer alone: forward, backward of a given upstream gradient, SGD-momentum update.
    sparse, opt, lazy, dense_net, dense_opt = make(1)
    first = dense_net[0]

    def sparse_layer(i):
        s = batch[i]
        h = sparse.first_layer(act_t[s], dense_t[s])
        opt.zero_grad()
        h.backward(upstream[s])
        opt.step()
        lazy.step()

    def dense_layer(i):
        s = batch[i]
        h = first(x_t[s])
        dense_opt.zero_grad()
        h.backward(upstream[s])
        dense_opt.step()

    layer_sparse, layer_dense = timed(sparse_layer, args.steps), timed(dense_layer, args.steps)
    sparse.eval()
    with torch.no_grad():
        reference = first(x_t)
        layer_diff = float((sparse.first_layer(act_t, dense_t) - reference).abs().max() / reference.abs().max())

    # The floor for the sparse side: the gather-and-sum of the forward pass plus one read and
    # rewrite of the rows the batch uses, in the weight and in its momentum.
    weight, buf = np.zeros((dim, args.hidden), np.float32), np.zeros((dim, args.hidden), np.float32)
    used = [np.unique(act[s]) for s in batch]
    floor = timed(lambda i: (sparse.sparse(act_t[batch[i]]), touch_rows(weight, buf, used[i], 1.0)), args.steps)
    # ... and with the backward pass's sums of each used row's gradients (the upstream gradient
    # times the one-hot input: every frame's gradient row added into each row it uses).
    groups = [grouped(act[s]) for s in batch]
    grads = [np.ascontiguousarray(upstream[s].numpy()) for s in batch]
    floor_grad = timed(lambda i: (sparse.sparse(act_t[batch[i]]),
                                  touch_rows_with_gradients(weight, buf, *groups[i], grads[i], 1.0)), args.steps)

    # 2. The whole network (3 hidden layers, dropout 0.5, MSE): one training step.
    sparse, opt, lazy, dense_net, dense_opt = make(3)

    def sparse_net(i):
        s = batch[i]
        loss = ((sparse(act_t[s], dense_t[s]) - y[s]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        lazy.step()

    def dense_step(i):
        s = batch[i]
        loss = ((dense_net(x_t[s]) - y[s]) ** 2).mean()
        dense_opt.zero_grad()
        loss.backward()
        dense_opt.step()

    net_sparse, net_dense = timed(sparse_net, args.steps), timed(dense_step, args.steps)

    # 3. The first layer's forward pass alone (inference).
    with torch.no_grad():
        fwd_sparse = timed(lambda i: sparse.first_layer(act_t[batch[i]], dense_t[batch[i]]), args.steps)
        fwd_dense = timed(lambda i: first(x_t[batch[i]]), args.steps)

    print(
        f"{'archive ' + args.dump if args.dump else 'made-up frames'}, PH+DV input: {dim} dimensions, "
        f"{act.shape[1]} active one-hot positions + {dense.shape[1]} dense values per frame; "
        f"{args.hidden} units, batch {BATCH}, one thread, {args.steps} batches"
    )
    print(
        f"weight rows used per batch: {np.mean(rows):.0f} of {dim} ({100 * np.mean(rows) / dim:.0f}%); "
        f"first-layer outputs after these steps, sparse vs dense: max |diff| / max |output| = {layer_diff:.1e}"
    )
    print(
        f"floor of any exact sparse first layer here (forward gather + one rewrite of the used rows): "
        f"{floor:.0f} frames/s, i.e. at most {floor / layer_dense:.1f}x the dense one-hot layer; the sparse layer "
        f"runs at {layer_sparse / floor:.2f} of it"
    )
    print(
        f"floor with the backward pass's gradient sums into the used rows as well: {floor_grad:.0f} frames/s; "
        f"the sparse layer runs at {layer_sparse / floor_grad:.2f} of it"
    )
    print()
    print("| frames/s | sparse first layer | dense one-hot nn.Linear | speed-up |")
    print("|---|---|---|---|")
    print(
        f"| first layer: forward + backward + SGD-momentum update | {layer_sparse:.0f} | {layer_dense:.0f} | "
        f"{layer_sparse / layer_dense:.1f}x |"
    )
    print(f"| first layer: forward only | {fwd_sparse:.0f} | {fwd_dense:.0f} | {fwd_sparse / fwd_dense:.1f}x |")
    print(
        f"| whole network (3 x {args.hidden}): training step | {net_sparse:.0f} | {net_dense:.0f} | "
        f"{net_sparse / net_dense:.1f}x |"
    )


if __name__ == "__main__":
    main()

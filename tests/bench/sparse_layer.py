"""Benchmark (not a test): training frames/s of the DNN with the sparse first layer (EmbeddingBag
gather-and-sum over the active one-hot positions) against the same network with a dense first
layer over the full one-hot input vector, same batches, one run, one thread.
  python tests/bench/sparse_layer.py [hidden_units] [steps]
"""

import sys
import time

import numpy as np
import torch

from vsynth.dnn.model import DNN
from vsynth.features.frames import Compact, active_indices, dimension, expand

GROUPS = [
    "ph_window",
    "ph_position",
    "ph_number",
    "ph_span",
    "ph_acoustic",
    "ph_context",
    "syl_ph",
    "word",
    "phrase",
    "utterance",
    "dv_window",
    "dv_position",
    "dv_number",
    "dv_span",
    "dv_context",
    "dv_phones",
    "syl_dv",
]


def main() -> None:
    torch.set_num_threads(1)
    hidden = int(sys.argv[1]) if len(sys.argv) > 1 else 512
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 30
    num_dvs, batch = 160, 100
    rng = np.random.default_rng(0)
    n = batch * steps
    ids = np.zeros((n, 12), np.int32)
    ids[:, 0] = np.repeat(rng.integers(0, 41, n // 8 + 1), 8)[:n]
    ids[:, 6] = np.repeat(rng.integers(1, num_dvs + 1, n // 14 + 1), 14)[:n]
    ids[:, 1:6] = rng.integers(0, 41, (n, 5))
    ids[:, 7:12] = rng.integers(0, num_dvs + 1, (n, 5))
    c = Compact(ids, rng.normal(size=(n, 28)).astype(np.float32))
    act, dense, pos = active_indices(c, GROUPS, num_dvs)
    x = expand(c, GROUPS, num_dvs)
    y = rng.normal(size=(n, 90)).astype(np.float32)
    dim = dimension(GROUPS, num_dvs)
    torch.manual_seed(0)
    sparse_model = DNN(dim, pos, 90, 3, hidden, 0.5)
    dense_first = sparse_model.dense_first_layer()
    dense_model = torch.nn.Sequential(dense_first, *[m for m in sparse_model.body])

    def run(forward, params):
        opt = torch.optim.SGD(params, lr=0.1, momentum=0.9)
        t0 = time.perf_counter()
        for i in range(steps):
            s = slice(i * batch, (i + 1) * batch)
            loss = ((forward(s) - torch.from_numpy(y[s])) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return n / (time.perf_counter() - t0)

    act_t, dense_t, x_t = torch.from_numpy(act), torch.from_numpy(dense), torch.from_numpy(x)
    fps_sparse = run(lambda s: sparse_model(act_t[s], dense_t[s]), sparse_model.parameters())
    fps_dense = run(lambda s: dense_model(x_t[s]), dense_model.parameters())

    # The first layer alone: forward and backward (gradients of its weights), no optimiser step.
    def layer_only(forward, params):
        t0 = time.perf_counter()
        for i in range(steps):
            s = slice(i * batch, (i + 1) * batch)
            for p in params:
                p.grad = None
            forward(s).sum().backward()
        return n / (time.perf_counter() - t0)

    bag_sparse = torch.nn.EmbeddingBag(dim, hidden, mode="sum", sparse=True)
    lin_dense = torch.nn.Linear(len(pos), hidden)
    fps_layer_sparse = layer_only(
        lambda s: bag_sparse(act_t[s]) + lin_dense(dense_t[s]),
        list(bag_sparse.parameters()) + list(lin_dense.parameters()),
    )
    fps_layer_dense = layer_only(lambda s: dense_first(x_t[s]), list(dense_first.parameters()))
    print(
        f"PH+DV input: {dim} dimensions, {act.shape[1]} active one-hot positions + {dense.shape[1]} dense values "
        f"per frame; 3 x {hidden} tanh, batch {batch}, one thread"
    )
    print("| first layer | training frames/s |")
    print("|---|---|")
    print(f"| sparse (EmbeddingBag gather-and-sum) | {fps_sparse:.0f} |")
    print(f"| dense one-hot nn.Linear | {fps_dense:.0f} |")
    print(f"| speed-up, whole network with SGD + momentum | {fps_sparse / fps_dense:.1f}x |")
    print(f"| first layer alone, forward + backward: sparse gradients | {fps_layer_sparse:.0f} |")
    print(f"| first layer alone, forward + backward: dense nn.Linear | {fps_layer_dense:.0f} |")
    print(f"| speed-up, first layer alone | {fps_layer_sparse / fps_layer_dense:.1f}x |")


if __name__ == "__main__":
    main()

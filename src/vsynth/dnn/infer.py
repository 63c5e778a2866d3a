"""The trained networks' forward passes in numpy, for synthesis: no torch to import.

Training is torch's (autograd, the optimisers); what synthesis needs of a trained network is one
forward pass in eval mode (no dropout), a few small matrix products per utterance. ``import torch``
alone took 1.7-1.9 s of every synthesis tool's start (dnn_synth, dv_predict, duration predict) on
this machine's cores, three times per sentence in ``local/animate.sh``. These classes take the
weights of a torch state dict as numpy arrays (from :func:`vsynth.utils.torchfile.load`, or from a
module in hand by :func:`numpy_state`) and compute what the torch modules compute, in float32
(tests/test_dnn.py checks them against the modules on random inputs and weights).
"""

from __future__ import annotations

import re

import numpy as np


def numpy_state(module) -> dict[str, np.ndarray]:
    """A torch module's state dict as numpy arrays (copies)."""
    return {k: v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}


def _linears(state: dict[str, np.ndarray], prefix: str, where: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (weight, bias) of the nn.Linear layers ``<prefix><index>`` of an nn.Sequential, in order."""
    pattern = re.compile(rf"^{re.escape(prefix)}(\d+)\.weight$")
    index = sorted(int(m.group(1)) for k in state if (m := pattern.match(k)))
    if not index:
        raise ValueError(f"{where}: no linear layers {prefix}<k> in the model's weights")
    out = []
    for i in index:
        w, b = state[f"{prefix}{i}.weight"], state.get(f"{prefix}{i}.bias")
        if w.ndim != 2 or b is None or b.shape != (w.shape[0],):
            raise ValueError(f"{where}: layer {prefix}{i} is not a linear layer with a bias")
        out.append((np.ascontiguousarray(w.T, np.float32), b.astype(np.float32)))
    for (w1, _), (w2, _) in zip(out, out[1:]):
        if w1.shape[1] != w2.shape[0]:
            raise ValueError(f"{where}: layers of {w1.shape[1]} and {w2.shape[0]} units do not chain")
    return out


class SparseNetwork:
    """:class:`vsynth.dnn.model.DNN` in eval mode: tanh(sum of the active positions' rows of the
    sparse weight + the dense part's linear layer), then the body's tanh layers and the linear
    output."""

    def __init__(self, state: dict[str, np.ndarray], where: str = "the model"):
        try:
            self.sparse = np.ascontiguousarray(state["sparse.weight"], np.float32)  # (dim, H)
            self.dense_w = np.ascontiguousarray(state["dense.weight"].T, np.float32)  # (nd, H)
            self.dense_b = state["dense.bias"].astype(np.float32)
        except KeyError as e:
            raise ValueError(f"{where}: not a vsynth DNN (no {e.args[0]} among its weights)") from None
        self.body = _linears(state, "body.", where)
        if self.dense_w.shape[1] != self.sparse.shape[1] or self.body[0][0].shape[0] != self.sparse.shape[1]:
            raise ValueError(f"{where}: the first layer's parts and the body do not chain")
        self.dim = self.sparse.shape[0]
        self.dense_dim = self.dense_w.shape[0]
        self.out_dim = self.body[-1][0].shape[1]

    def __call__(self, active: np.ndarray, dense: np.ndarray) -> np.ndarray:
        """Outputs (N, out) of N frames: ``active`` (N, A) one-hot positions, ``dense`` (N, nd)."""
        h = np.asarray(dense, np.float32) @ self.dense_w + self.dense_b
        rows = self.sparse[active[:, 0]] if active.shape[1] else np.zeros_like(h)
        for j in range(1, active.shape[1]):  # the bag's rows summed in order, as embedding_bag sums
            rows += self.sparse[active[:, j]]
        h += rows
        for w, b in self.body:
            h = np.tanh(h, out=h)
            h = h @ w + b
        return h


class Mlp:
    """An nn.Sequential of nn.Linear layers with ReLU between them (and dropout, nothing in eval
    mode): the duration model's network."""

    def __init__(self, state: dict[str, np.ndarray], where: str = "the model"):
        self.layers = _linears(state, "", where)
        self.in_dim = self.layers[0][0].shape[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, np.float32)
        for k, (w, b) in enumerate(self.layers):
            if k:
                h = np.maximum(h, 0, out=h)
            h = h @ w + b
        return h


def log_softmax(z: np.ndarray) -> np.ndarray:
    """log_softmax over the last axis, in float64."""
    z = np.asarray(z, np.float64)
    z = z - z.max(-1, keepdims=True)
    return z - np.log(np.exp(z).sum(-1, keepdims=True))


def read_checkpoint(path) -> dict:
    """A trainer's checkpoint as a dict with its ``model`` weights; a file that is none is a
    ValueError naming it."""
    from vsynth.utils.torchfile import load

    try:
        state = load(path)
    except ValueError as e:
        raise ValueError(f"{path}: not a readable checkpoint ({str(e).split(': ', 1)[-1]})") from None
    if not isinstance(state, dict) or not isinstance(state.get("model"), dict):
        raise ValueError(f"{path}: not a checkpoint of this trainer")
    return state


def load_trained(path, data_dim: int, dense_positions: np.ndarray, out_dim: int) -> SparseNetwork:
    """The network of a stage-8 checkpoint (best.pt), for inputs of ``data_dim`` dimensions (the
    dense part at ``dense_positions``) and ``out_dim`` outputs; a file that is not such a checkpoint
    or does not fit is a ValueError naming it."""
    state = read_checkpoint(path)
    if isinstance(state.get("arch"), dict):
        model = state["arch"].get("model")
        raise ValueError(f"{path}: a checkpoint of sequence model '{model}', not of the seed's DNN")
    net = SparseNetwork(state["model"], str(path))
    if (net.dim, net.dense_dim, net.out_dim) != (data_dim, len(dense_positions), out_dim):
        raise ValueError(
            f"{path}: the model does not fit inputs of {data_dim} and outputs of {out_dim} dimensions (it has "
            f"{net.dim} inputs, {net.dense_dim} of them dense, and {net.out_dim} outputs)"
        )
    return net

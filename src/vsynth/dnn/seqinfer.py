"""The sequence models' forward passes in numpy, for synthesis without torch (as
:mod:`vsynth.dnn.infer` does for the DNN): one utterance at a time, eval mode, float32.
tests/test_seq.py checks every model family against its torch module."""

from __future__ import annotations

import math

import numpy as np

from vsynth.dnn.infer import read_checkpoint
from vsynth.dnn.seqconfig import MODELS, config_from_arch, frames_each_side, sinusoids, window_taps


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _layer_norm(x: np.ndarray, w: np.ndarray, b: np.ndarray, eps: float = 1e-5) -> np.ndarray:
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * w + b


class SeqNetwork:
    """A trained :class:`vsynth.dnn.seq.SeqModel` from its state dict (numpy arrays) and ``arch``;
    ``net(active (T, A), dense (T, nd))`` -> (T, out)."""

    def __init__(self, state: dict[str, np.ndarray], arch: dict, rate: float, where: str = "the model"):
        if not isinstance(arch, dict) or arch.get("model") not in MODELS:
            raise ValueError(f"{where}: not a sequence model checkpoint (no known 'arch')")
        self.arch, self.where = arch, where
        self.s = {k: np.asarray(v, np.float32) for k, v in state.items()}
        try:
            self.bag = self.s["input.bag.weight"]
            self.dense_w, self.dense_b = self.s["input.dense.weight"].T.copy(), self.s["input.dense.bias"]
            self.out_w, self.out_b = self.s["output.weight"].T.copy(), self.s["output.bias"]
        except KeyError as e:
            raise ValueError(f"{where}: not a vsynth sequence model (no {e.args[0]} among its weights)") from None
        self.dim, self.dense_dim = self.bag.shape[0], self.dense_w.shape[0]
        self.rate = rate
        self.r = int(arch.get("frames_per_step", 1))
        if arch["model"] == "window":
            self.reach_out = frames_each_side(arch["output_window_ms"], rate)
            self.taps, self.step = window_taps(config_from_arch(arch), rate)
            self.out_dim = self.out_w.shape[1] // (2 * self.reach_out + 1)
            if self.s["window_in.weight"].shape[2] != 2 * self.taps + 1:
                raise ValueError(f"{where}: its input window does not fit features at {rate:g} fps")
        elif arch["model"] in ("rnn", "transformer"):
            self.out_dim = self.out_w.shape[1] // self.r
        else:
            self.out_dim = self.out_w.shape[1]

    def _linear(self, name: str, x: np.ndarray) -> np.ndarray:
        return x @ self.s[f"{name}.weight"].T + self.s[f"{name}.bias"]

    def __call__(self, active: np.ndarray, dense: np.ndarray) -> np.ndarray:
        t = len(active)
        x = np.asarray(dense, np.float32) @ self.dense_w + self.dense_b
        for j in range(active.shape[1]):
            x += self.bag[active[:, j]]
        x = np.tanh(x)
        model = self.arch["model"]
        if model == "ffn":
            k = 0
            while f"hidden.{k}.weight" in self.s:
                x = np.tanh(self._linear(f"hidden.{k}", x))
                k += 1
            return x @ self.out_w + self.out_b
        if model == "window":
            return self._window(x)
        r = self.r
        steps = -(-t // r)
        if r > 1:
            x = np.vstack([x, np.zeros((steps * r - t, x.shape[1]), np.float32)]).reshape(steps, -1)
        y = self._rnn(x) if model == "rnn" else self._transformer(x)
        return (y @ self.out_w + self.out_b).reshape(steps * r, self.out_dim)[:t]

    def _window(self, x: np.ndarray) -> np.ndarray:
        t, u = x.shape
        w = self.s["window_in.weight"]  # (H, U, 2 taps + 1)
        reach = self.taps * self.step
        padded = np.vstack([np.zeros((reach, u), np.float32), x, np.zeros((reach, u), np.float32)])
        h = np.full((t, w.shape[0]), 0.0, np.float32) + self.s["window_in.bias"]
        for j in range(w.shape[2]):  # the dilated convolution as a sum over the window's taps
            h += padded[j * self.step : j * self.step + t] @ w[:, :, j].T
        h = np.tanh(h)
        k = 0
        while f"hidden.{k}.weight" in self.s:
            h = np.tanh(self._linear(f"hidden.{k}", h))
            k += 1
        pred = (h @ self.out_w + self.out_b).reshape(t, 2 * self.reach_out + 1, self.out_dim)
        total = np.zeros((t, self.out_dim), np.float32)
        count = np.zeros((t, 1), np.float32)
        for j, o in enumerate(range(-self.reach_out, self.reach_out + 1)):
            if o >= 0:
                total[o:] += pred[: t - o, j]
                count[o:] += 1
            else:
                total[:o] += pred[-o:, j]
                count[:o] += 1
        return total / np.maximum(count, 1.0)

    def _rnn(self, x: np.ndarray) -> np.ndarray:
        a = self.arch
        directions = ("", "_reverse") if a["bidirectional"] else ("",)
        for layer in range(a["layers"]):
            outs = []
            for suffix in directions:
                name = f"l{layer}{suffix}"
                w_ih, w_hh = self.s[f"rnn.weight_ih_{name}"], self.s[f"rnn.weight_hh_{name}"]
                b_ih, b_hh = self.s[f"rnn.bias_ih_{name}"], self.s[f"rnn.bias_hh_{name}"]
                seq = x[::-1] if suffix else x
                y = (_gru if a["cell"] == "gru" else _lstm)(seq @ w_ih.T + b_ih, w_hh.T.copy(), b_hh)
                outs.append(y[::-1] if suffix else y)
            x = np.hstack(outs) if len(outs) > 1 else outs[0]
        return x

    def _transformer(self, x: np.ndarray) -> np.ndarray:
        a = self.arch
        t = len(x)
        x = self._linear("project", x) + sinusoids(t, a["hidden_units"])
        heads = a["heads"]
        u = x.shape[1]
        bias = np.zeros((t, t), np.float32)
        if a["causal"]:
            bias[np.triu_indices(t, 1)] = -np.inf
        for layer in range(a["layers"]):
            p = f"layers.{layer}"
            h = _layer_norm(x, self.s[f"{p}.norm1.weight"], self.s[f"{p}.norm1.bias"])
            q, k, v = self._linear(f"{p}.qkv", h).reshape(t, 3, heads, u // heads).transpose(1, 2, 0, 3)
            z = q @ k.transpose(0, 2, 1) / math.sqrt(u // heads) + bias
            z = np.exp(z - z.max(-1, keepdims=True))
            att = z / z.sum(-1, keepdims=True)
            y = (att @ v).transpose(1, 0, 2).reshape(t, u)
            x = x + self._linear(f"{p}.out", y)
            h = _layer_norm(x, self.s[f"{p}.norm2.weight"], self.s[f"{p}.norm2.bias"])
            x = x + self._linear(f"{p}.ff2", np.maximum(self._linear(f"{p}.ff1", h), 0.0))
        return _layer_norm(x, self.s["norm.weight"], self.s["norm.bias"])


def _gru(gi: np.ndarray, w_hh_t: np.ndarray, b_hh: np.ndarray) -> np.ndarray:
    """torch's GRU over precomputed input projections gi (T, 3H): gates r, z, n."""
    t, h3 = gi.shape
    n_h = h3 // 3
    h = np.zeros(n_h, np.float32)
    out = np.empty((t, n_h), np.float32)
    for i in range(t):
        gh = h @ w_hh_t + b_hh
        r = _sigmoid(gi[i, :n_h] + gh[:n_h])
        z = _sigmoid(gi[i, n_h : 2 * n_h] + gh[n_h : 2 * n_h])
        n = np.tanh(gi[i, 2 * n_h :] + r * gh[2 * n_h :])
        h = (1.0 - z) * n + z * h
        out[i] = h
    return out


def _lstm(gi: np.ndarray, w_hh_t: np.ndarray, b_hh: np.ndarray) -> np.ndarray:
    """torch's LSTM over precomputed input projections gi (T, 4H): gates i, f, g, o."""
    t, h4 = gi.shape
    n_h = h4 // 4
    h = np.zeros(n_h, np.float32)
    c = np.zeros(n_h, np.float32)
    out = np.empty((t, n_h), np.float32)
    for i in range(t):
        g = gi[i] + h @ w_hh_t + b_hh
        c = _sigmoid(g[n_h : 2 * n_h]) * c + _sigmoid(g[:n_h]) * np.tanh(g[2 * n_h : 3 * n_h])
        h = _sigmoid(g[3 * n_h :]) * np.tanh(c)
        out[i] = h
    return out


def load_seq_trained(path, rate: float, data_dim: int, dense_dim: int, out_dim: int) -> SeqNetwork:
    """The network of a sequence model's checkpoint (best.pt) for inputs of ``data_dim`` dimensions
    (``dense_dim`` of them dense) and ``out_dim`` outputs at ``rate`` fps; a file that is not such a
    checkpoint, or does not fit, is a ValueError naming it."""
    state = read_checkpoint(path)
    if "arch" not in state:
        raise ValueError(f"{path}: a checkpoint of the seed's DNN, not of a sequence model")
    net = SeqNetwork(state["model"], state["arch"], rate, str(path))
    if (net.dim, net.dense_dim, net.out_dim) != (data_dim, dense_dim, out_dim):
        raise ValueError(
            f"{path}: the model does not fit inputs of {data_dim} and outputs of {out_dim} dimensions (it has "
            f"{net.dim} inputs, {net.dense_dim} of them dense, and {net.out_dim} outputs)"
        )
    return net

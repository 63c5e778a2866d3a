"""The live acoustic model on a stream: audio in chunks, AAM frames out as soon as they are known
(issue 45).

:class:`AcousticStream` runs the live variant's whole synthesis incrementally: the filterbank
frame by frame (:class:`vsynth.acoustic.features.OnlineFbank`), the causal normalisation, the input
shifted ``lookahead_ms`` ahead, the causal LSTM one step (``frames_per_step`` frames) at a time with
its state carried, and the streaming MLPG. Frame t comes out once the audio up to t plus the model's
look-ahead (at most 100 ms) is in; nothing later than that changes it (tests/test_acoustic.py).
At the end of the stream, :meth:`finish` gives the frames left, exactly as the offline synthesis of
the whole recording by the same model (:meth:`vsynth.acoustic.model.AcousticModel.trajectory`)."""

from __future__ import annotations

import numpy as np

from vsynth.acoustic.features import CausalCmvn, OnlineFbank
from vsynth.acoustic.model import SAMPLE_RATE, STREAM_HOLD, AcousticModel
from vsynth.dnn.seqinfer import _sigmoid


class AcousticStream:
    """Feed 16 kHz int16-scale samples with :meth:`push` (any chunk size); each call returns the AAM
    statics (k, D) of the frames now decided; :meth:`finish` returns the rest. ``delay_frames``:
    how far (in frames) the last frame given out lags the audio taken, at most."""

    def __init__(self, model: AcousticModel):
        from vsynth.mlpg import StreamingMLPG

        if not model.live:
            raise ValueError(f"{model.exp}: not a live (causal) acoustic model; its look-ahead is the whole recording")
        a = model.acoustic
        self.model = model
        self.fbank = OnlineFbank(a.fbank(model.rate))
        self.cmvn = CausalCmvn(model.stats["fbank_mean"], model.stats["fbank_var"], a.prior_frames)
        self.shift = a.shift_frames(model.rate)
        self.r = int(model.net.arch.get("frames_per_step", 1))
        self.s = model.net.s
        self.layers = int(model.net.arch["layers"])
        units = int(model.net.arch["hidden_units"])
        self.h = [np.zeros(units, np.float32) for _ in range(self.layers)]
        self.c = [np.zeros(units, np.float32) for _ in range(self.layers)]
        self.mlpg = StreamingMLPG(model.variances, a.stream_ahead, hold=STREAM_HOLD)
        self.pending = np.zeros((0, model.net.dense_w.shape[1]), np.float32)  # first-layer outputs not yet stepped
        self.seen = 0  # normalised feature frames taken
        self.last = None  # the last normalised feature frame (the shift repeats it at the end)
        self.samples = 0
        self.finished = False

    def _first_layer(self, x: np.ndarray) -> np.ndarray:
        net = self.model.net
        return np.tanh(x.astype(np.float32) @ net.dense_w + net.dense_b)

    def _step(self, x: np.ndarray) -> np.ndarray:
        """One recurrence step over a step's concatenated first-layer outputs -> its r frames' means."""
        for k in range(self.layers):
            g = (x @ self.s[f"rnn.weight_ih_l{k}"].T + self.s[f"rnn.bias_ih_l{k}"]
                 + self.h[k] @ self.s[f"rnn.weight_hh_l{k}"].T + self.s[f"rnn.bias_hh_l{k}"])
            n = len(self.h[k])
            self.c[k] = _sigmoid(g[n : 2 * n]) * self.c[k] + _sigmoid(g[:n]) * np.tanh(g[2 * n : 3 * n])
            self.h[k] = (_sigmoid(g[3 * n :]) * np.tanh(self.c[k])).astype(np.float32)
            x = self.h[k]
        net = self.model.net
        return (x @ net.out_w + net.out_b).reshape(self.r, net.out_dim)

    def _network(self, frames: np.ndarray, final: bool) -> np.ndarray:
        """The means of the network's output frames that ``frames`` (normalised, in order) complete."""
        if len(frames):
            self.pending = np.vstack([self.pending, self._first_layer(frames)])
        outs = []
        while len(self.pending) >= self.r:
            outs.append(self._step(self.pending[: self.r].reshape(-1)))
            self.pending = self.pending[self.r :]
        if final and len(self.pending):  # the last step padded with zeros after the first layer, as offline
            k = len(self.pending)
            pad = np.vstack([self.pending, np.zeros((self.r - k, self.pending.shape[1]), np.float32)])
            outs.append(self._step(pad.reshape(-1))[:k])
            self.pending = self.pending[:0]
        if not outs:
            return np.zeros((0, 3 * self.mlpg.d))
        y = np.vstack(outs)
        return y * self.model.stats["outputs_std"] + self.model.stats["outputs_mean"]

    def _take(self, logmel: np.ndarray, final: bool) -> np.ndarray:
        x = self.cmvn(logmel) if len(logmel) else np.zeros((0, logmel.shape[1]), np.float32)
        if len(x):
            self.last = x[-1]
        # network input t is feature frame t + shift: the first ``shift`` feature frames only open the window
        skip = max(0, min(self.shift - self.seen, len(x)))
        self.seen += len(x)
        x = x[skip:]
        if final and self.last is not None:
            total = self.seen
            # the end: inputs for the last ``shift`` output frames repeat the last feature frame
            x = np.vstack([x, np.repeat(self.last[None, :], min(self.shift, total), axis=0)])
        means = self._network(x, final)
        out = self.mlpg.push(means) if len(means) else np.zeros((0, self.mlpg.d))
        if final:
            out = np.vstack([out, self.mlpg.finish()])
        return out

    def push(self, samples: np.ndarray) -> np.ndarray:
        if self.finished:
            raise ValueError("the stream is finished")
        samples = np.asarray(samples).reshape(-1)
        self.samples += len(samples)
        return self._take(self.fbank.accept(samples), False)

    def finish(self) -> np.ndarray:
        self.finished = True
        return self._take(self.fbank.finish(), True)

    @property
    def emitted(self) -> int:
        return self.mlpg.emitted

    def lookahead_ms(self) -> float:
        return self.model.acoustic.total_lookahead_ms(self.model.net_config, self.model.rate)


def stream_file(model: AcousticModel, samples: np.ndarray, chunk_ms: float = 20.0):
    """Yield (samples taken, frames out) as a recording is fed in ``chunk_ms`` chunks (a file read
    as it would arrive live); the frames together are the whole trajectory."""
    stream = AcousticStream(model)
    step = max(int(SAMPLE_RATE * chunk_ms / 1000), 1)
    x = np.asarray(samples).reshape(-1)
    for i in range(0, len(x), step):
        yield min(i + step, len(x)), stream.push(x[i : i + step])
    yield len(x), stream.finish()

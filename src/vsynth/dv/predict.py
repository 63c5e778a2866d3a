"""Stage 5: dynamic visemes predicted from the time-aligned phones, for utterances nobody filmed.

Method: a frame classifier and a segmental decoder (a hybrid semi-Markov model).

- **Frame classifier.** The DNN of stage 8 (sparse first layer, tanh layers) with a softmax over
  the DVs, trained with cross-entropy to name the oracle DV (stage 4's, from the training videos) of
  every training frame. Its inputs are a PH feature system (``conf/features/<features>.yaml``)
  computed from the phone-only labels of stage 6: the K=33 phone window, phone contexts, positions,
  syllable, word, phrase and utterance features. Nothing of the utterance's video or AAM track.
- **Segmental decoder.** A DV is a whole gesture with a typical length (its cluster includes the
  log duration), so the sequence is found by a semi-Markov Viterbi search over segmentations of
  the utterance into DVs: the score of a DV segment is the sum over its frames of the classifier's
  scaled log likelihood (log posterior minus ``prior_scale`` x log prior), plus ``duration_weight``
  x the log-normal log density of its length under that DV's training lengths, plus
  ``transition_weight`` x the log DV bigram probability (add-one smoothed, from the training DV
  sequences), plus ``segment_bonus`` (an insertion bonus, as in speech recognisers). Boundaries
  fall anywhere, inside phones or at their edges, and a DV covers as many phones as its length
  and the posteriors say: the seed's many-to-many relation.

Why this and not a lattice over phone substrings (Taylor et al. 2012): the classifier shares
statistics across contexts through the network instead of needing each phone substring to have
been seen with each DV, and the decoder adds what a frame classifier cannot know, the DV
durations and their succession. The decoder's four weights are tuned on the dev set.

The training set's own DVs for training the DV systems in the matched condition come from a
jackknife: fold k is decoded by a predictor (classifier and decoder statistics) trained on the
other folds, so no training utterance is predicted by a model that saw it.
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.data.ctm import Segment
from vsynth.dnn.infer import SparseNetwork, log_softmax, numpy_state
from vsynth.features.frames import active_indices, compact_features, dimension
from vsynth.features.generalise import InputRange
from vsynth.features.outputs import floor_std
from vsynth.utils.fileio import atomic_write, save_torch
from vsynth.utils.torchfile import load

if TYPE_CHECKING:
    from vsynth.dnn.systems import FeatureSystem
from vsynth.dv.learn import dv_symbol
from vsynth.features.frames import segments_per_frame
from vsynth.labels.context import Structure, load_labels, read_label_scps

WEIGHTS = ("prior_scale", "duration_weight", "transition_weight", "segment_bonus")


class NoDvPathError(ValueError):
    """The decoder finds no sequence of DVs that covers the utterance."""


@dataclass
class PredictorConfig:
    """conf/dvpred.yaml states and documents every value."""

    RANGES = {
        "hidden_layers": "[0, inf)", "hidden_units": "[1, inf)", "dropout": "[0, 1)",
        "learning_rate": "(0, inf)", "momentum": "[0, 1)", "batch_size": "[1, inf)",
        "epochs": "[1, inf)", "seed": "[0, inf)", "threads": "[1, inf)", "folds": "[2, inf)",
        "min_ms": "(0, inf)", "max_ms": "(0, inf)", "log_std_floor": "(0, inf)",
        "prior_scale": "[0, inf)", "duration_weight": "[0, inf)", "transition_weight": "[0, inf)",
    }

    features: str  # the PH feature system of the classifier's inputs (conf/features/<name>.yaml)
    hidden_layers: int
    hidden_units: int
    dropout: float
    learning_rate: float
    momentum: float
    batch_size: int
    epochs: int
    seed: int
    threads: int
    folds: int  # jackknife folds for the training set's predicted DVs
    min_ms: float  # shortest DV the decoder places, ms: stage 4's min_length_ms, never in this file
    max_ms: float  # longest DV the decoder places, ms

    def frames(self, rate: float) -> tuple[int, int]:
        """(shortest, longest) DV in frames at ``rate`` fps: 4 and 60 at 100 fps for 40 and 600 ms."""
        low = max(1, int(round(self.min_ms * rate / 1000.0)))
        return low, max(low, int(round(self.max_ms * rate / 1000.0)))
    log_std_floor: float  # floor of a DV's log-duration standard deviation
    prior_scale: list  # decoder weights: each a list, the best combination on dev is kept
    duration_weight: list
    transition_weight: list
    segment_bonus: list  # added to the score of every DV segment (more, shorter DVs)


def load_predictor_config(path, min_ms: float) -> PredictorConfig:
    """The predictor's settings file, its shortest DV ``min_ms`` that of the DVs it learns (stage 4's
    ``min_length_ms``, read from the DV model's dv.yaml: the one place it is stated)."""
    from vsynth.utils.config import ConfigError, load_dataclass, read_settings

    if "min_ms" in read_settings(path, ConfigError):
        raise ConfigError(f"{path}: min_ms is not a predictor setting: it is stage 4's min_length_ms (conf/dv.yaml)")
    config = load_dataclass(PredictorConfig, path, min_ms=min_ms)
    if not 0 < config.min_ms <= config.max_ms or config.folds < 2:
        raise ValueError(f"{path}: need 0 < min_ms <= max_ms and folds >= 2")
    for name in WEIGHTS:
        value = getattr(config, name)
        setattr(config, name, [float(v) for v in (value if isinstance(value, list) else [value])])
    return config


# --- inputs ---------------------------------------------------------------------------------------
def num_frames_of(st: Structure, rate: float) -> int:
    """Frames an utterance's labels cover: the end of its last phone."""
    return int(round(st.phones[-1].end * rate))


def phone_structures(label_dir) -> dict[str, Structure]:
    """The phones of every utterance of a stage-6 label dir, without DVs: phone-only labels
    (``make_labels.sh --dv-ctm none``), or labels with a DV tier, which is checked and dropped."""

    return {
        utt: replace(load_labels(utt, phone_path, dv_path), dvs=None)
        for utt, (phone_path, dv_path) in sorted(read_label_scps(label_dir).items())
    }


@dataclass
class Inputs:
    utts: list[str]
    offsets: np.ndarray
    active: np.ndarray
    dense: np.ndarray  # raw numerics (not yet normalised) and acoustic classes
    dim: int
    positions: np.ndarray


def frame_inputs(structures: dict[str, Structure], groups: list[str], rate: float, window: int) -> Inputs:
    """The inputs of the utterances at ``rate`` fps, their unit windows ``window`` frames each side."""

    acts, dens, offsets, pos = [], [], [0], None
    for utt, st in structures.items():
        c = compact_features(st, num_frames_of(st, rate), {}, rate)
        a, d, pos = active_indices(c, groups, 0, window)
        acts.append(a)
        dens.append(d)
        offsets.append(offsets[-1] + len(a))
    if pos is None:
        raise ValueError("no utterances")
    return Inputs(
        list(structures), np.array(offsets), np.vstack(acts), np.vstack(dens), dimension(groups, 0, window), pos
    )


def frame_targets(dvs: list[Segment], num_frames: int, dv_index: dict[str, int], rate: float) -> np.ndarray:
    ids = np.array([dv_index[d.symbol] for d in dvs])
    return ids[segments_per_frame(dvs, num_frames, rate)]


# --- the decoder's statistics ---------------------------------------------------------------------
@dataclass
class DecoderStats:
    log_prior: np.ndarray  # (N,) frame-level DV log prior
    log_mean: np.ndarray  # (N,) mean log length, frames
    log_std: np.ndarray  # (N,)
    log_bigram: np.ndarray  # (N + 1, N): row N is the utterance start

    def duration_table(self, min_frames: int, max_frames: int) -> np.ndarray:
        """(N, max_frames + 1) log-normal log density (normalised over the allowed lengths)."""
        d = np.arange(max_frames + 1, dtype=float)
        with np.errstate(divide="ignore"):
            ld = np.log(np.maximum(d, 1e-12))
        z = (ld[None, :] - self.log_mean[:, None]) / self.log_std[:, None]
        table = -0.5 * z**2 - np.log(self.log_std[:, None]) - ld[None, :]
        table[:, :min_frames] = -np.inf
        norm = np.logaddexp.reduce(table[:, min_frames:], axis=1)
        return table - norm[:, None]


def decoder_stats(ctms: list[list[Segment]], dv_index: dict[str, int], rate: float, floor: float) -> DecoderStats:
    n = len(dv_index)
    frames = np.zeros(n)
    logs: list[list[float]] = [[] for _ in range(n)]
    bigram = np.ones((n + 1, n))  # add-one
    for segs in ctms:
        prev = n
        for s in segs:
            j = dv_index[s.symbol]
            length = max(1, int(round((s.end - s.start) * rate)))
            frames[j] += length
            logs[j].append(math.log(length))
            bigram[prev, j] += 1
            prev = j
    all_logs = np.concatenate([np.array(v) for v in logs if v])
    mean = np.array([np.mean(v) if v else all_logs.mean() for v in logs])
    std = np.array([np.std(v) if len(v) > 1 else all_logs.std() for v in logs])
    with np.errstate(divide="ignore"):
        log_prior = np.log(frames / frames.sum())
    return DecoderStats(
        log_prior,
        mean,
        np.maximum(std, floor),
        np.log(bigram / bigram.sum(1, keepdims=True)),
    )


# --- the semi-Markov Viterbi search ---------------------------------------------------------------
def _numba_viterbi():
    from numba import njit

    @njit(cache=True)
    def viterbi(cum, dur, trans, start):
        # Laid out for the inner loops: a DV's cumulative scores and entry scores over time are rows
        # (contiguous in the duration loop), and the transitions are taken a row of trans at a time
        # (contiguous over the DV entered). Scores of -inf never win a strict ">", so the search
        # visits only finite entries and each DV's finite durations, in the order (and with the
        # ties broken) as a plain search over every (d, i) would.
        t_max, n = cum.shape[0] - 1, cum.shape[1]
        d_max = dur.shape[1] - 1
        cum_t = np.ascontiguousarray(cum.T)
        alpha = np.full((t_max + 1, n), -np.inf)
        back_d = np.zeros((t_max + 1, n), np.int64)
        back_i = np.full((t_max + 1, n), -1, np.int64)
        into = np.full((n, t_max + 1), -np.inf)
        into_i = np.full((n, t_max + 1), -1, np.int64)
        d_lo = np.full(n, d_max + 1, np.int64)
        d_hi = np.zeros(n, np.int64)
        for j in range(n):
            into[j, 0] = start[j]
            for d in range(1, d_max + 1):
                if dur[j, d] != -np.inf:
                    d_lo[j] = min(d_lo[j], d)
                    d_hi[j] = d
        best_into = np.empty(n)
        best_from = np.empty(n, np.int64)
        for t in range(1, t_max + 1):
            for j in range(n):
                cj, ij, dj = cum_t[j], into[j], dur[j]
                ct = cj[t]
                best = -np.inf
                bd = 0
                for d in range(d_lo[j], min(d_hi[j], t) + 1):
                    s = t - d
                    v = ij[s] + dj[d] + ct - cj[s]
                    if v > best:
                        best = v
                        bd = d
                alpha[t, j] = best
                back_d[t, j] = bd
                back_i[t, j] = into_i[j, t - bd] if bd > 0 else -1
            if t < t_max:
                best_into[:] = -np.inf
                best_from[:] = -1
                for i in range(n):
                    a = alpha[t, i]
                    if a == -np.inf:
                        continue
                    row = trans[i]
                    for j in range(n):
                        v = a + row[j]
                        if v > best_into[j]:
                            best_into[j] = v
                            best_from[j] = i
                for j in range(n):
                    into[j, t] = best_into[j]
                    into_i[j, t] = best_from[j]
        return alpha, back_d, back_i

    return viterbi


_VITERBI = None


def search(cum: np.ndarray, dur: np.ndarray, trans: np.ndarray, start: np.ndarray):
    """The semi-Markov Viterbi search (compiled on first use): cumulative emission scores cum
    (T + 1, N), duration scores dur (N, D + 1), transition scores trans (N, N) and start scores (N,)
    -> (alpha, back_d, back_i), each (T + 1, N): the best score of a DV ending at each frame, its
    duration and the DV before it."""
    global _VITERBI
    if _VITERBI is None:
        _VITERBI = _numba_viterbi()
    return _VITERBI(cum, np.ascontiguousarray(dur), np.ascontiguousarray(trans), start)


def decode(
    log_post: np.ndarray,
    stats: DecoderStats,
    min_frames: int,
    max_frames: int,
    prior_scale: float,
    duration_weight: float,
    transition_weight: float,
    segment_bonus: float = 0.0,
    utt: str = "",
) -> list[tuple[int, int, int]]:
    """Best DV segmentation of an utterance's frame log posteriors (T, N): [(start, end, dv), ...]
    in frames, covering [0, T). Raises :class:`NoDvPathError` when no sequence fits."""
    t_max = len(log_post)
    # DVs that never occurred in training (log prior -inf) can neither start nor last: no path uses them.
    allowed = np.isfinite(stats.log_prior)
    emis = log_post - prior_scale * np.where(allowed, stats.log_prior, 0.0)
    cum = np.vstack([np.zeros((1, emis.shape[1])), np.cumsum(emis, axis=0)])
    dur = duration_weight * stats.duration_table(min_frames, max_frames) + segment_bonus
    dur[~allowed] = -np.inf
    trans = transition_weight * stats.log_bigram[:-1]
    start = np.where(allowed, transition_weight * stats.log_bigram[-1], -np.inf)
    alpha, back_d, back_i = search(cum, dur, trans, start)
    j = int(np.argmax(alpha[t_max]))
    if not np.isfinite(alpha[t_max, j]):
        raise NoDvPathError(
            f"utterance {utt}: no DV sequence covers its {t_max} frames "
            f"(each DV lasts {min_frames}-{max_frames} frames)"
        )
    segs, t = [], t_max
    while t > 0:
        d = int(back_d[t, j])
        segs.append((t - d, t, j))
        j, t = int(back_i[t, j]), t - d
    return segs[::-1]


def to_segments(path: list[tuple[int, int, int]], rate: float) -> list[Segment]:
    return [Segment(s / rate, e / rate, dv_symbol(j)) for s, e, j in path]


# --- the classifier -------------------------------------------------------------------------------
def _normalise(inputs: Inputs, mean: np.ndarray, std: np.ndarray, dense_range: InputRange) -> np.ndarray:
    """The dense inputs clipped to their training range (vsynth.features.generalise), z-normalised."""
    return ((dense_range.clip(inputs.dense)[0] - mean) / std).astype(np.float32)


def train_classifier(config: PredictorConfig, inputs: Inputs, targets: np.ndarray, num_dvs: int, log=print):
    """A DNN with a softmax over the DVs; returns (model, dense mean, dense std, dense range)."""
    import torch

    from vsynth.dnn.model import DNN
    from vsynth.dnn.train import optimisers, run_epoch

    torch.set_num_threads(config.threads)
    mean, std = inputs.dense.mean(0), floor_std(inputs.dense.std(0)).astype(np.float32)
    dense_range = InputRange.fit(inputs.dense)
    dense = _normalise(inputs, mean, std, dense_range)
    torch.manual_seed(config.seed)
    model = DNN(inputs.dim, inputs.positions, num_dvs, config.hidden_layers, config.hidden_units, config.dropout)
    opt, lazy = optimisers(model, config.learning_rate, config.momentum)
    rng = np.random.default_rng(config.seed)
    loss_fn = torch.nn.CrossEntropyLoss()
    labels = targets.astype(np.int64)
    for epoch in range(1, config.epochs + 1):
        t0 = time.time()
        correct = [0.0]

        def count(logits, y, correct=correct):
            correct[0] += float((logits.argmax(1) == y).sum())

        total = run_epoch(model, opt, lazy, (inputs.active, dense), labels, config.batch_size,
                          lambda logits, y, n: loss_fn(logits, y), config.seed, epoch, rng, on_batch=count)
        log(
            f"epoch {epoch}: cross-entropy {total / len(labels):.3f}, frame accuracy {correct[0] / len(labels):.3f} "
            f"({time.time() - t0:.1f} s)"
        )
    model.eval()
    return model, mean, std, dense_range


def log_posteriors(
    model, inputs: Inputs, mean: np.ndarray, std: np.ndarray, dense_range: InputRange
) -> dict[str, np.ndarray]:
    """Per utterance, the (frames, DVs) log posteriors of the classifier: ``model`` a
    :class:`vsynth.dnn.infer.SparseNetwork` (a loaded predictor's) or the torch DNN just trained
    (run through its weights in the same numpy code)."""

    net = model if isinstance(model, SparseNetwork) else SparseNetwork(numpy_state(model))
    dense = _normalise(inputs, mean, std, dense_range)
    out = {}
    for k, utt in enumerate(inputs.utts):
        s, e = inputs.offsets[k], inputs.offsets[k + 1]
        out[utt] = log_softmax(net(inputs.active[s:e], dense[s:e]))
    return out


# --- evaluation -----------------------------------------------------------------------------------
def _frame_labels(segs: list[Segment], rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(per-frame DV symbol index into the segment list's symbols, inner boundary frames)."""
    bounds = np.array([int(round(s.start * rate)) for s in segs[1:]])
    n = int(round(segs[-1].end * rate))
    names = np.array([s.symbol for s in segs])
    return names[segments_per_frame(segs, n, rate)], bounds


def _matched(ref: np.ndarray, hyp: np.ndarray, tol: int) -> int:
    """Boundaries of ``hyp`` matched one-to-one to boundaries of ``ref`` within ``tol`` frames."""
    used = np.zeros(len(ref), bool)
    hits = 0
    for h in hyp:
        if not len(ref):
            break
        d = np.abs(ref - h).astype(float)
        d[used] = np.inf
        k = int(np.argmin(d))
        if d[k] <= tol:
            used[k] = True
            hits += 1
    return hits


def compare(
    oracle: dict[str, list[Segment]], predicted: dict[str, list[Segment]], rate: float, tolerance_s: float = 0.02
) -> dict:
    """Frame accuracy, boundary precision/recall/F1 within ``tolerance_s`` (inner boundaries of each
    utterance), and DVs per second, of predicted DV CTMs against the oracle ones."""
    tol = int(round(tolerance_s * rate))
    correct = total = hits = n_ref = n_hyp = 0
    seconds = ref_dvs = hyp_dvs = 0.0
    utts = sorted(set(oracle) & set(predicted))
    for utt in utts:
        r, rb = _frame_labels(oracle[utt], rate)
        h, hb = _frame_labels(predicted[utt], rate)
        n = min(len(r), len(h))
        correct += int((r[:n] == h[:n]).sum())
        total += n
        hits += _matched(rb, hb, tol)
        n_ref += len(rb)
        n_hyp += len(hb)
        seconds += oracle[utt][-1].end
        ref_dvs += len(oracle[utt])
        hyp_dvs += len(predicted[utt])
    precision, recall = hits / max(n_hyp, 1), hits / max(n_ref, 1)
    return {
        "utterances": len(utts),
        "frame_accuracy": correct / max(total, 1),
        "boundary_precision": precision,
        "boundary_recall": recall,
        "boundary_f1": 2 * precision * recall / max(precision + recall, 1e-12),
        "tolerance_ms": 1000 * tol / rate,
        "dvs_per_second_predicted": hyp_dvs / max(seconds, 1e-9),
        "dvs_per_second_oracle": ref_dvs / max(seconds, 1e-9),
    }


def phone_baseline(train: dict[str, Structure], train_dvs: dict[str, list[Segment]], rate: float) -> dict[str, str]:
    """The trivial predictor: each phone's most frequent DV over the training frames it covers."""

    counts: dict[str, Counter] = {}
    overall: Counter = Counter()
    for utt, st in train.items():
        dvs = train_dvs.get(utt)
        if not dvs:
            continue
        n = num_frames_of(st, rate)
        names = [d.symbol for d in dvs]
        dv_at = segments_per_frame(dvs, n, rate)
        ph_at = segments_per_frame(st.phones, n, rate)
        for t in range(n):
            counts.setdefault(st.phones[ph_at[t]].symbol, Counter())[names[dv_at[t]]] += 1
            overall[names[dv_at[t]]] += 1
    table = {ph: c.most_common(1)[0][0] for ph, c in counts.items()}
    table["<unseen>"] = overall.most_common(1)[0][0]
    return table


def baseline_segments(st: Structure, table: dict[str, str]) -> list[Segment]:
    """Phone boundaries, each phone named by its most frequent DV; neighbours with the same DV merged."""
    out: list[Segment] = []
    for p in st.phones:
        dv = table.get(p.symbol, table["<unseen>"])
        if out and out[-1].symbol == dv:
            out[-1] = Segment(out[-1].start, p.end, dv)
        else:
            out.append(Segment(p.start, p.end, dv))
    return out


# --- the whole predictor: train, tune, jackknife, save, load --------------------------------------
@dataclass
class Predictor:
    config: PredictorConfig
    groups: list[str]
    model: object  # the torch DNN when fitted, a vsynth.dnn.infer.SparseNetwork when loaded
    mean: np.ndarray
    std: np.ndarray
    dense_range: InputRange  # the dense inputs' training range, which every input is clipped to
    stats: DecoderStats
    weights: dict  # WEIGHTS: prior_scale, duration_weight, transition_weight, segment_bonus
    rate: float
    num_dvs: int
    window: int  # frames each side of the inputs' unit windows

    def predict(self, structures: dict[str, Structure], log=None) -> tuple[dict[str, list[Segment]], dict[str, str]]:
        """DV CTMs of the utterances, and {utt: reason} for those with no DV path."""
        inputs = frame_inputs(structures, self.groups, self.rate, self.window)
        posts = log_posteriors(self.model, inputs, self.mean, self.std, self.dense_range)
        out, bad = {}, {}
        for utt in inputs.utts:
            try:
                path = decode(
                    posts[utt], self.stats, *self.config.frames(self.rate), utt=utt, **self.weights
                )
            except NoDvPathError as e:
                bad[utt] = str(e)
                if log:
                    log(f"WARNING: skipping {utt}: {e}")
                continue
            out[utt] = to_segments(path, self.rate)
        return out, bad

    def save(self, path) -> None:
        """Saved with torch (the classifier the torch DNN that :func:`fit` trained)."""

        state = {
            "config": asdict(self.config),
            "groups": self.groups,
            "model": self.model.state_dict(),
            "dim": self.model.dim,
            "positions": self.model.dense_positions.numpy(),
            "mean": self.mean,
            "std": self.std,
            "dense_low": self.dense_range.low,
            "dense_high": self.dense_range.high,
            "stats": asdict(self.stats),
            "weights": self.weights,
            "rate": self.rate,
            "num_dvs": self.num_dvs,
            "window": self.window,
        }
        save_torch(state, path)


def load_predictor(path) -> Predictor:
    """A saved predictor, its classifier a :class:`vsynth.dnn.infer.SparseNetwork` (read without
    torch: prediction runs it forwards only)."""

    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no DV predictor (run stage 5)")
    s = load(path)
    if "dense_low" not in s or set(s["config"]) != {f.name for f in fields(PredictorConfig)}:
        raise ValueError(f"{path}: a DV predictor saved by an older vsynth; rerun stage 5 (./run.sh --stage 5)")
    config = PredictorConfig(**s["config"])
    model = SparseNetwork(s["model"], str(path))
    if (model.dim, model.dense_dim, model.out_dim) != (s["dim"], len(s["positions"]), s["num_dvs"]):
        raise ValueError(f"{path}: the classifier's layers do not match its record of {s['dim']} inputs and "
                         f"{s['num_dvs']} DVs")
    return Predictor(
        config,
        s["groups"],
        model,
        s["mean"],
        s["std"],
        InputRange(s["dense_low"], s["dense_high"]),
        DecoderStats(**s["stats"]),
        s["weights"],
        s["rate"],
        s["num_dvs"],
        s["window"],
    )


def fit(
    config: PredictorConfig,
    system: FeatureSystem,
    structures: dict[str, Structure],
    dvs: dict[str, list[Segment]],
    dv_names: list[str],
    rate: float,
    weights: dict | None = None,
    log=print,
) -> Predictor:
    """Classifier and decoder statistics from the utterances that have oracle DVs."""
    dv_index = {n: i for i, n in enumerate(dv_names)}
    use = {u: st for u, st in structures.items() if u in dvs}
    groups, window = system.groups, system.window(rate)
    inputs = frame_inputs(use, groups, rate, window)
    targets = np.concatenate([frame_targets(dvs[u], num_frames_of(st, rate), dv_index, rate) for u, st in use.items()])
    model, mean, std, dense_range = train_classifier(config, inputs, targets, len(dv_names), log)
    stats = decoder_stats([dvs[u] for u in use], dv_index, rate, config.log_std_floor)
    if weights is None:
        weights = {name: getattr(config, name)[0] for name in WEIGHTS}
    return Predictor(config, groups, model, mean, std, dense_range, stats, weights, rate, len(dv_names), window)


def tune(predictor: Predictor, dev: dict[str, Structure], dev_dvs: dict[str, list[Segment]], log=print) -> list[dict]:
    """Grid search of the decoder weights on dev, by boundary F1 + frame accuracy; sets the best."""
    use = {u: st for u, st in dev.items() if u in dev_dvs}
    inputs = frame_inputs(use, predictor.groups, predictor.rate, predictor.window)
    posts = log_posteriors(predictor.model, inputs, predictor.mean, predictor.std, predictor.dense_range)
    c = predictor.config
    trials = []
    for values in itertools.product(*(getattr(c, name) for name in WEIGHTS)):
        w = dict(zip(WEIGHTS, values))
        pred = {}
        for utt, lp in posts.items():
            try:
                path = decode(lp, predictor.stats, *c.frames(predictor.rate), utt=utt, **w)
            except NoDvPathError:
                continue
            pred[utt] = to_segments(path, predictor.rate)
        scores = compare(dev_dvs, pred, predictor.rate)
        trials.append({**w, **scores, "objective": scores["frame_accuracy"] + scores["boundary_f1"]})
        log(
            "dev: " + ", ".join(f"{k} {v}" for k, v in w.items()) + f": frame accuracy {scores['frame_accuracy']:.3f}, "
            f"boundary F1 {scores['boundary_f1']:.3f}, {scores['dvs_per_second_predicted']:.2f} DVs/s "
            f"(oracle {scores['dvs_per_second_oracle']:.2f})"
        )
    best = max(trials, key=lambda t: t["objective"])
    predictor.weights = {k: best[k] for k in WEIGHTS}
    return trials


def jackknife(
    config: PredictorConfig,
    system: FeatureSystem,
    structures: dict[str, Structure],
    dvs: dict[str, list[Segment]],
    dv_names: list[str],
    rate: float,
    weights: dict,
    log=print,
    folds: list[int] | None = None,
) -> tuple[dict[str, list[Segment]], dict[str, str]]:
    """Predicted DVs of every training utterance (of the given ``folds``, 0-based; default all) from
    a predictor trained on the other folds. Fold k holds the utterances i with i % folds == k."""
    utts = sorted(u for u in structures if u in dvs)
    out, bad = {}, {}
    for k in range(config.folds) if folds is None else folds:
        if not 0 <= k < config.folds:
            raise ValueError(f"fold {k + 1}: there are {config.folds} folds")
        held = [u for i, u in enumerate(utts) if i % config.folds == k]
        rest = {u: structures[u] for i, u in enumerate(utts) if i % config.folds != k}
        log(f"jackknife fold {k + 1}/{config.folds}: training on {len(rest)}, predicting {len(held)} utterances")
        p = fit(config, system, rest, dvs, dv_names, rate, weights, log)
        pred, b = p.predict({u: structures[u] for u in held}, log)
        out.update(pred)
        bad.update(b)
    return out, bad


def write_report(figures: dict, path, trials: list[dict], timings: dict, scored: list[str] | None = None) -> None:
    """``scored``: the sets' descriptions where they are not the recipe's split (a new set scored with
    ``--out-dir``; :func:`vsynth.corpus.info.header_lines`)."""
    lines = [
        "# DV prediction from phones (stage 5)",
        "",
        *header_lines(scored=scored),
        "Predicted DV sequences against the oracle DVs (stage 4, read off each utterance's own video), "
        f"boundaries within ±{next(iter(figures.values()))['predictor']['tolerance_ms']:.0f} ms. "
        "The baseline names each phone "
        "with its most frequent DV over the training frames (phone boundaries, equal neighbours merged). "
        "The training set's figures are the jackknife's (each fold predicted by a model that did not see it).",
        "",
        "| set | predictor | utterances | frame accuracy | boundary precision | boundary recall | boundary F1 "
        "| DVs/s predicted | DVs/s oracle |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, per in figures.items():
        for who, f in per.items():
            lines.append(
                f"| {name} | {who} | {f['utterances']} | {f['frame_accuracy']:.3f} | {f['boundary_precision']:.3f} | "
                f"{f['boundary_recall']:.3f} | {f['boundary_f1']:.3f} | {f['dvs_per_second_predicted']:.2f} | "
                f"{f['dvs_per_second_oracle']:.2f} |"
            )
    lines += ["", "Decoder weights tried on dev (the best by frame accuracy + boundary F1 is kept):", ""]
    lines += [
        "| prior scale | duration weight | transition weight | segment bonus | frame accuracy | boundary F1 | DVs/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in trials:
        lines.append(
            f"| {t['prior_scale']} | {t['duration_weight']} | {t['transition_weight']} | "
            f"{t.get('segment_bonus', 0.0)} | "
            f"{t['frame_accuracy']:.3f} | {t['boundary_f1']:.3f} | {t['dvs_per_second_predicted']:.2f} |"
        )
    lines += ["", "| step | wall time (s) |", "|---|---|"] + [f"| {k} | {v:.1f} |" for k, v in timings.items()]
    with atomic_write(path) as f:
        f.write("\n".join(lines) + "\n")


def log_to(stream=sys.stderr):
    def log(msg: str) -> None:
        print(f"dv_predict: {msg}", file=stream, flush=True)

    return log

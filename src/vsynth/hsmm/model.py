"""The HSMM baseline of Thangthai et al. 2016 (stages 8-9), built the way the HTS demo builds it.

- **Models:** five-state left-to-right hidden semi-Markov models, one per full-context phone label of
  stage 6 (the ``/A:`` DV field ignored: the baseline is phone-based), one diagonal Gaussian per state
  over the 90-D AAM static + delta + delta-delta stream, and an explicit Gaussian duration per state.
- **Training**, in the demo's order:
  1. monophones initialised from the phone alignment: uniform state segmentation of every phone of
     at least five frames, then Viterbi re-segmentation (``init_passes``) inside the aligned phone,
     on the output densities alone (the state durations are estimated from its segmentation);
  2. embedded re-estimation with HSMM forward-backward (``embedded_passes``). The search is
     constrained by the phone boundaries: a phone's states may only occupy its aligned frames widened
     by ``boundary_margin`` frames each side (so phones shorter than five frames can still take five);
  3. cloning to full context and one pass to collect each context's state occupancies and
     sufficient statistics (the clones equal their monophone, so this is the last pass's alignment);
  4. decision-tree clustering with MDL stopping (:mod:`vsynth.hsmm.tree`): one tree per state
     position and one for the 5-D state-duration vector, with the question file's questions and a
     minimum leaf occupancy;
  5. re-estimation of the tied models (``tied_passes``).
- **Generation** (:func:`generate`): state durations from the duration tree, fitted to the phone's
  duration where the labels' timings are kept (``d = mu + rho var``, rho shared by the phone's states,
  as HTS does with label times); then MLPG over the states' means and variances, optionally
  (``gv``) with each trajectory rescaled about its mean to the training set's mean per-utterance
  variance (a post-filter, not HTS's GV-constrained generation). Unseen contexts fall to the trees'
  leaves.

A state that gets no data keeps its previous (for a phone never seen, the global) mean and variance;
it is reported, never NaN.
"""

from __future__ import annotations

import functools
import json
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vsynth.data.datadir import feat_dim
from vsynth.features.outputs import with_deltas
from vsynth.hsmm.core import NEG, forward_backward, gaussian_logpdf, viterbi
from vsynth.hsmm.tree import Tree, build_tree, ml_gaussian
from vsynth.labels.context import LabelError, parse_labels, read_label_scps
from vsynth.labels.questions import Question, QuestionFileError, parse_question_text, parse_questions
from vsynth.phones import PHONES
from vsynth.utils.config import load_dataclass
from vsynth.utils.fileio import atomic_path

_DV_FIELD = re.compile(r"/A:[^/]*")
NO_DV = "/A:x^x-x+x=x@x"
_ASKS_DV = re.compile(r"/A:\**[^*/]")  # a pattern that asks about the DV field (not one that only ends at it)


class HsmmError(ValueError):
    """Bad input to the HSMM: the message names the file or utterance."""


@dataclass
class HsmmConfig:
    """conf/hsmm.yaml states and documents every value."""

    RANGES = {
        "num_states": "[1, inf)", "frame_rate": "(0, inf)", "boundary_margin": "[0, inf)",
        "init_passes": "[0, inf)", "embedded_passes": "[0, inf)", "tied_passes": "[0, inf)",
        "mdl_factor": "[0, inf)", "min_occupancy": "[0, inf)", "min_duration_occupancy": "[0, inf)",
        "var_floor": "(0, inf)", "duration_var_floor": "(0, inf)", "tolerance": "[0, inf)",
        "min_share": "(0, 1]",
    }

    num_states: int
    boundary_margin: int
    init_passes: int
    embedded_passes: int
    tied_passes: int
    mdl_factor: float
    min_occupancy: float
    min_duration_occupancy: float
    var_floor: float
    duration_var_floor: float
    gv: bool
    tolerance: int
    min_share: float = 0.95
    frame_rate: float | None = None  # the training data's AAM stream rate (set at training)


def load_hsmm_config(path) -> HsmmConfig:
    c = load_dataclass(HsmmConfig, path)
    if c.num_states < 1 or c.boundary_margin < 0 or c.mdl_factor <= 0 or c.var_floor <= 0:
        raise ValueError(f"{path}: need num_states >= 1, boundary_margin >= 0, mdl_factor > 0 and var_floor > 0")
    if c.duration_var_floor <= 0 or min(c.init_passes, c.embedded_passes, c.tied_passes) < 0:
        raise ValueError(f"{path}: need duration_var_floor > 0 and pass counts >= 0")
    return c


def context_of(label: str) -> str:
    """The model name of a full-context label: the label with its DV field cleared."""
    return _DV_FIELD.sub(NO_DV, label, count=1)


@dataclass
class Utt:
    utt: str
    contexts: list[str]  # model name of each phone
    phones: np.ndarray  # monophone index of each phone
    starts: np.ndarray  # frames
    ends: np.ndarray
    obs: np.ndarray | None = None  # (T, 3D) static + delta + delta-delta

    @property
    def num_frames(self) -> int:
        return int(self.ends[-1])


def read_utterance(utt: str, phone_path: str, dv_path: str | None, rate: float) -> Utt:
    """An utterance's labels, checked by :func:`parse_labels` (a label that does not parse raises
    naming the file, line and utterance)."""
    lines = Path(phone_path).read_text(encoding="utf-8").splitlines()
    dv_lines = Path(dv_path).read_text(encoding="utf-8").splitlines() if dv_path else None
    st = parse_labels(utt, lines, dv_lines, phone_path, dv_path or "")
    contexts = [context_of(line.split(maxsplit=2)[2]) for line in lines if line.strip()]
    index = {p: i for i, p in enumerate(PHONES)}
    phones = []
    for k, seg in enumerate(st.phones):
        if seg.symbol not in index:
            raise HsmmError(f"{phone_path}:{k + 1}: utterance {utt}: phone '{seg.symbol}' is not in the phone set")
        phones.append(index[seg.symbol])
    starts = np.array([int(round(s.start * rate)) for s in st.phones], np.int64)
    ends = np.array([int(round(s.end * rate)) for s in st.phones], np.int64)
    starts[1:] = ends[:-1]  # the frame grid: each phone starts where the last ended
    if starts[0] != 0 or np.any(ends <= starts):
        raise HsmmError(
            f"{phone_path}: utterance {utt}: phones must start at 0 and cover at least one frame each at {rate:g} fps"
        )
    return Utt(utt, contexts, np.array(phones, np.int64), starts, ends)


def read_label_dir(label_dir, rate: float, utts=None) -> tuple[list[Utt], list[str]]:
    """Every utterance of a stage-6 label dir (or those of ``utts``); bad ones are returned by name."""
    labels = read_label_scps(label_dir)
    out, bad = [], []
    for utt in sorted(labels) if utts is None else utts:
        if utt not in labels:
            bad.append(f"{utt}: no labels in {label_dir}")
            continue
        try:
            out.append(read_utterance(utt, *labels[utt], rate))
        except (LabelError, HsmmError, OSError) as e:
            bad.append(str(e))
    return out, bad


def attach_features(utts: list[Utt], data_dir, tolerance: int) -> tuple[list[Utt], list[str]]:
    """Each utterance's AAM features (data_dir/feats.scp) with deltas; its last phone is cut or
    stretched to the stream's length where they differ by at most ``tolerance`` frames."""
    from vsynth.utils.kaldi_io import load_scp

    feats = load_scp(Path(data_dir) / "feats.scp", dim=feat_dim(data_dir))
    out, bad = [], []
    for u in utts:
        if u.utt not in feats:
            bad.append(f"utterance {u.utt}: no AAM features in {data_dir}/feats.scp")
            continue
        y = np.asarray(feats[u.utt], np.float64)
        diff = u.num_frames - len(y)
        if abs(diff) > tolerance:
            bad.append(f"utterance {u.utt}: labels cover {u.num_frames} frames, the AAM stream {len(y)}")
            continue
        if not np.all(np.isfinite(y)):
            bad.append(f"utterance {u.utt}: non-finite AAM features in {data_dir}/feats.scp")
            continue
        ends = u.ends.copy()
        ends[-1] = len(y)
        if ends[-1] <= u.starts[-1]:
            bad.append(f"utterance {u.utt}: its last phone falls past the AAM stream's {len(y)} frames")
            continue
        out.append(Utt(u.utt, u.contexts, u.phones, u.starts, ends, with_deltas(y).astype(np.float64)))
    return out, bad


# ---------------------------------------------------------------------------------------------------
# Statistics


@dataclass
class Stats:
    """Accumulated statistics of K output Gaussians and K duration Gaussians (one per state)."""

    occ: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    dcount: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    loglik: float = 0.0
    frames: int = 0
    failed: list = field(default_factory=list)

    @classmethod
    def zeros(cls, k: int, dim: int, k_dur: int | None = None) -> "Stats":
        kd = k if k_dur is None else k_dur
        return cls(np.zeros(k), np.zeros((k, dim)), np.zeros((k, dim)), np.zeros(kd), np.zeros(kd), np.zeros(kd))


def _phone_blocks(u: Utt, means, variances, state_models, margin: int, num_states: int):
    """logb in core's layout for the chain of u's states, with windows widened by ``margin``."""
    t = u.num_frames
    lo_p = np.maximum(u.starts - margin, 0)
    hi_p = np.minimum(u.ends + margin, t)
    blocks = []
    for n in range(len(u.phones)):
        m = state_models[n * num_states : (n + 1) * num_states]
        blocks.append(gaussian_logpdf(u.obs[lo_p[n] : hi_p[n]], means[m], variances[m]).ravel())
    lo = np.repeat(lo_p, num_states)
    hi = np.repeat(hi_p, num_states)
    widths = hi - lo
    off = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.int64)
    return np.concatenate(blocks), off, lo, hi


def accumulate_utt(u: Utt, stats: Stats, params, state_models, dur_models, keys, dur_keys, margin, num_states):
    """One utterance's HSMM forward-backward into ``stats`` (rows ``keys``/``dur_keys`` per state).
    Returns its log likelihood (NEG where no segmentation fits)."""
    means, variances, dmean, dvar = params
    logb, off, lo, hi = _phone_blocks(u, means, variances, state_models, margin, num_states)
    logp, gamma, ed, ed2 = forward_backward(logb, off, lo, hi, u.num_frames, dmean[dur_models], dvar[dur_models])
    if logp <= NEG:
        return NEG
    for n in range(0, len(lo), num_states):  # a phone's states share one window
        w = hi[n] - lo[n]
        g = gamma[off[n] : off[n] + num_states * w].reshape(num_states, w)
        x = u.obs[lo[n] : hi[n]]
        k = keys[n : n + num_states]
        stats.occ[k] += g.sum(1)
        stats.s1[k] += g @ x
        stats.s2[k] += g @ (x * x)
    np.add.at(stats.dcount, dur_keys, 1.0)
    np.add.at(stats.d1, dur_keys, ed)
    np.add.at(stats.d2, dur_keys, ed2)
    return logp


def m_step(stats: Stats, prev_mean, prev_var, var_floor, prev_dmean, prev_dvar, dur_floor, names, log):
    """ML parameters from statistics; a state with no data keeps its previous ones (reported)."""
    have = stats.occ > 1e-6
    mean, var = prev_mean.copy(), prev_var.copy()
    m, v = ml_gaussian(stats.occ, stats.s1, stats.s2, var_floor)
    mean[have], var[have] = m[have], v[have]
    dhave = stats.dcount > 1e-6
    dmean, dvar = prev_dmean.copy(), prev_dvar.copy()
    m, v = ml_gaussian(stats.dcount, stats.d1[:, None], stats.d2[:, None], dur_floor)
    dmean[dhave], dvar[dhave] = m[dhave, 0], v[dhave, 0]
    empty = [names(k) for k in np.flatnonzero(~have)]
    if empty and log is not None:
        shown = ", ".join(empty[:12]) + (f" and {len(empty) - 12} more" if len(empty) > 12 else "")
        log(f"hsmm: {len(empty)} states with no data keep their previous (floored) parameters: {shown}")
    return mean, var, dmean, dvar, empty


# ---------------------------------------------------------------------------------------------------
# Questions


def usable_questions(path) -> tuple[list[Question], list[Question]]:
    """The question file's questions (a malformed file raises naming it); those about the DV
    field (/A:) are set apart, as the phone-based HSMM ignores that field."""
    questions = parse_questions(path)
    phone = [q for q in questions if not any(_ASKS_DV.search(p) for p in q.patterns)]
    dv = [q for q in questions if q not in phone]
    return phone, dv


_FIELDS = re.compile(
    r"^(?P<LL>[^\^]+)\^(?P<L>[^-]+)-(?P<C>[^+]+)\+(?P<R>[^=]+)=(?P<RR>[^@]+)@(?P<pf>[^_]+)_(?P<pb>[^/]+)"
    r"(?P<A>/A:[^/]*)/B:(?P<st>[^-]+)-(?P<np>[^@]+)@(?P<sf>[^-]+)-(?P<sb>[^&]+)&(?P<spf>[^-]+)-(?P<spb>[^/]+)"
    r"/C:(?P<ns>[^@]+)@(?P<wf>[^-]+)-(?P<wb>[^/]+)/D:(?P<ps>[^-]+)-(?P<pw>[^@]+)@(?P<ppf>[^-]+)-(?P<ppb>[^/]+)"
    r"/E:(?P<us>[^-]+)-(?P<uw>[^-]+)-(?P<up>.+)$"
)
_PHONE_FIELDS = ("LL", "L", "C", "R", "RR")


def probe_contexts(context: str) -> list[str]:
    """``context`` with each field in turn set to every value it can take (phones or x for the phone
    fields, x and 0-99 for the others): what a question may ask of one field."""
    m = _FIELDS.match(context)
    if not m:
        return []
    out = []
    for name in m.re.groupindex:
        if name == "A":
            continue
        values = list(PHONES) + ["x"] if name in _PHONE_FIELDS else ["x"] + [str(v) for v in range(100)]
        a, b = m.span(name)
        out += [context[:a] + v + context[b:] for v in values]
    return out


@functools.lru_cache(maxsize=None)
def _multiline(pattern: str) -> re.Pattern:
    return re.compile(pattern, re.MULTILINE)


def answer_matrix(questions: list[Question], contexts: list[str]) -> np.ndarray:
    """(contexts, questions) bool: each question's anchored regex run once over all the contexts,
    one per line (the patterns' wildcards never cross a line)."""
    out = np.zeros((len(contexts), len(questions)), bool)
    if not contexts:
        return out
    if any("\n" in c for c in contexts):
        raise HsmmError("a context with a line break")
    text = "\n".join(contexts)
    line_starts = np.cumsum([0] + [len(c) + 1 for c in contexts[:-1]])
    for j, q in enumerate(questions):
        rx = _multiline(q.regex.pattern)
        hits = [m.start() for m in rx.finditer(text)]
        if hits:
            out[np.searchsorted(line_starts, hits, side="right") - 1, j] = True
    return out


def check_questions(questions: list[Question], contexts: list[str], path) -> np.ndarray:
    """The answers of the training contexts; a question that no label can match (neither a training
    context nor any one-field variant of one) raises, naming the file and the question."""
    answers = answer_matrix(questions, contexts)
    dead = np.flatnonzero(~answers.any(0))
    if len(dead):
        probes = probe_contexts(contexts[0]) if contexts else []
        for q in dead:
            if not any(questions[q](p) for p in probes):
                raise QuestionFileError(
                    f"{path}: question {questions[q].name} {{{','.join(questions[q].patterns)}}} matches no label: "
                    "check its patterns against the label format (vsynth.labels.context)"
                )
    return answers


# ---------------------------------------------------------------------------------------------------
# The model


@dataclass
class HsmmModel:
    config: HsmmConfig
    questions_text: str
    question_names: list[str]  # the questions the trees index, in order
    state_trees: list[Tree]
    duration_tree: Tree
    means: np.ndarray  # (sum of leaves of the state trees, 3D); state k's leaves from offsets[k]
    variances: np.ndarray
    offsets: np.ndarray
    dur_means: np.ndarray  # (duration leaves, num_states)
    dur_vars: np.ndarray
    gv: np.ndarray  # (D,) the training set's mean per-utterance variance of the statics
    _questions: list[Question] | None = None

    @property
    def static_dim(self) -> int:
        return self.means.shape[1] // 3

    def questions(self) -> list[Question]:
        if self._questions is None:
            by_name = {q.name: q for q in parse_question_text(self.questions_text, "the model's question file")}
            self._questions = [by_name[n] for n in self.question_names]
        return self._questions

    def leaves(self, contexts: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """(phones, states) rows into means/variances, and (phones,) rows into dur_means."""
        answers = answer_matrix(self.questions(), contexts)
        states = np.stack([self.offsets[k] + t.leaves_of(answers) for k, t in enumerate(self.state_trees)], 1)
        return states, self.duration_tree.leaves_of(answers)

    def save(self, path) -> None:
        arrays = {
            "means": self.means,
            "variances": self.variances,
            "offsets": self.offsets,
            "dur_means": self.dur_means,
            "dur_vars": self.dur_vars,
            "gv": self.gv,
            "config": np.array(json.dumps(asdict(self.config))),
            "questions_text": np.array(self.questions_text),
            "question_names": np.array(json.dumps(self.question_names)),
        }
        for k, t in enumerate(self.state_trees):
            arrays.update(t.to_arrays(f"state{k}"))
        arrays.update(self.duration_tree.to_arrays("duration"))
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)


def load_model(path) -> HsmmModel:
    with np.load(path) as z:
        config = HsmmConfig(**json.loads(str(z["config"])))
        trees = [Tree.from_arrays(z, f"state{k}") for k in range(config.num_states)]
        return HsmmModel(
            config,
            str(z["questions_text"]),
            json.loads(str(z["question_names"])),
            trees,
            Tree.from_arrays(z, "duration"),
            z["means"],
            z["variances"],
            z["offsets"],
            z["dur_means"],
            z["dur_vars"],
            z["gv"],
        )


# ---------------------------------------------------------------------------------------------------
# Training


def _init_monophones(utts, config, global_mean, global_var, floor, log):
    """Uniform segmentation, then Viterbi re-segmentation inside each aligned phone of >= S frames."""
    ns = config.num_states
    k = len(PHONES) * ns
    dim = global_mean.shape[0]
    mean = np.tile(global_mean, (k, 1))
    var = np.tile(global_var, (k, 1))
    long = [(u, n) for u in utts for n in range(len(u.phones)) if u.ends[n] - u.starts[n] >= ns]
    lengths = np.array([u.ends[n] - u.starts[n] for u, n in long], np.float64)
    dmean = np.full(k, max(float(lengths.mean()) / ns, 1.0) if len(lengths) else 2.0)
    dvar = np.full(k, max(float(lengths.var()) / ns, config.duration_var_floor) if len(lengths) else 10.0)
    history = []
    flat = np.full(ns, 1e12)
    segs = [np.array_split(np.arange(u.ends[n] - u.starts[n]), ns) for u, n in long]
    bounds = [np.cumsum([len(s) for s in seg]) for seg in segs]
    for it in range(config.init_passes + 1):
        stats = Stats.zeros(k, dim)
        total = 0.0
        for (u, n), ends in zip(long, bounds):
            x = u.obs[u.starts[n] : u.ends[n]]
            m = u.phones[n] * ns + np.arange(ns)
            if it > 0:  # Viterbi re-segmentation with the last estimate
                size = len(x)
                logb = gaussian_logpdf(x, mean[m], var[m]).ravel()
                lo = np.zeros(ns, np.int64)
                hi = np.full(ns, size, np.int64)
                off = np.arange(ns, dtype=np.int64) * size
                # No duration prior yet (HInit's Viterbi has only its transitions): the uniform
                # segmentation's durations would hold every phone to it.
                lp, ends = viterbi(logb, off, lo, hi, size, dmean[m], flat)
                total += lp
            starts = np.concatenate([[0], ends[:-1]])
            d = (ends - starts).astype(np.float64)
            stats.occ[m] += d
            stats.s1[m] += np.add.reduceat(x, starts, axis=0)
            stats.s2[m] += np.add.reduceat(x * x, starts, axis=0)
            stats.dcount[m] += 1
            stats.d1[m] += d
            stats.d2[m] += d * d
        mean, var, dmean, dvar, empty = m_step(
            stats, mean, var, floor, dmean, dvar, config.duration_var_floor, lambda j: _state_name(j, ns), None
        )
        if it > 0:
            frames = float(lengths.sum())
            history.append({"stage": "monophone init (Viterbi)", "pass": it, "loglik_per_frame": total / frames})
            log(f"hsmm: monophone initialisation, Viterbi pass {it}: log likelihood per frame {total / frames:.3f}")
    short = sum(1 for u in utts for n in range(len(u.phones)) if u.ends[n] - u.starts[n] < ns)
    log(
        f"hsmm: monophones initialised from {len(long)} aligned phones of >= {ns} frames "
        f"({short} shorter ones wait for embedded re-estimation)"
    )
    return mean, var, dmean, dvar, empty, history


def _state_name(k: int, ns: int) -> str:
    return f"{PHONES[k // ns]}[{k % ns + 2}]"  # HTS numbers the emitting states 2..6


def _e_step(utts, params, models_of, keys_of, k_out, k_dur, margin, ns, desc, progress=True):
    from tqdm import tqdm

    dim = utts[0].obs.shape[1]
    stats = Stats.zeros(k_out, dim, k_dur)
    for u in tqdm(utts, desc=desc, leave=False, disable=not progress, mininterval=5.0, file=sys.stderr):
        state_models, dur_models, keys, dur_keys = models_of(u) + keys_of(u)
        lp = accumulate_utt(u, stats, params, state_models, dur_models, keys, dur_keys, margin, ns)
        if lp <= NEG:
            stats.failed.append(u.utt)
            continue
        stats.loglik += lp
        stats.frames += u.num_frames
    return stats


def train(utts: list[Utt], config: HsmmConfig, questions_path, log=print, progress=True) -> tuple[HsmmModel, dict]:
    """Train the HSMM on utterances with features; returns the model and a report (history, tree
    sizes, timings)."""
    t0, c0 = time.time(), time.process_time()
    cpu = {}
    ns = config.num_states
    if not utts:
        raise HsmmError("no training utterances")
    questions, dv_questions = usable_questions(questions_path)
    if dv_questions:
        log(f"hsmm: {len(dv_questions)} questions about the DV field (/A:) are not used (the HSMM is phone-based)")
    allobs = np.concatenate([u.obs for u in utts])
    global_mean, global_var = allobs.mean(0), allobs.var(0)
    floor = config.var_floor * global_var
    statics = allobs.shape[1] // 3
    gv = np.mean([u.obs[:, :statics].var(0) for u in utts], 0)
    del allobs
    timings = {}
    mean, var, dmean, dvar, empty, history = _init_monophones(utts, config, global_mean, global_var, floor, log)
    timings["monophone_init_s"], cpu["monophone_init_s"] = time.time() - t0, time.process_time() - c0
    k_mono = len(PHONES) * ns

    def mono_models(u):
        m = (u.phones[:, None] * ns + np.arange(ns)[None, :]).ravel()
        return m, m

    # Embedded re-estimation of the monophones.
    t1, c1 = time.time(), time.process_time()
    margin = config.boundary_margin
    params = (mean, var, dmean, dvar)
    if config.embedded_passes:
        params, empty = _reestimate(
            utts,
            params,
            mono_models,
            (k_mono, k_mono),
            config.embedded_passes,
            config,
            floor,
            "monophone embedded",
            lambda j: _state_name(j, ns),
            history,
            log,
            progress,
        )
    mean, var, dmean, dvar = params
    timings["embedded_s"], cpu["embedded_s"] = time.time() - t1, time.process_time() - c1
    no_data = [_state_name(j, ns) for j in range(k_mono) if _state_name(j, ns) in empty]

    # Clone to full context: the clones equal their monophones, so one pass with the monophones,
    # accumulated by context, gives every context's statistics.
    t2, c2 = time.time(), time.process_time()
    contexts = sorted({c for u in utts for c in u.contexts})
    index = {c: i for i, c in enumerate(contexts)}
    n_inst = sum(len(u.phones) for u in utts)
    nc, dim = len(contexts), mean.shape[1]

    def context_keys(u):
        k = (np.array([index[c] for c in u.contexts])[:, None] * ns + np.arange(ns)[None, :]).ravel()
        return k, k

    stats = _e_step(
        utts,
        (mean, var, dmean, dvar),
        mono_models,
        context_keys,
        nc * ns,
        nc * ns,
        margin,
        ns,
        "full-context statistics",
        progress,
    )
    _report_pass(stats, history, "full-context statistics", 1, log)
    occ = stats.occ.reshape(nc, ns)
    s1 = stats.s1.reshape(nc, ns, dim)
    s2 = stats.s2.reshape(nc, ns, dim)
    dcount = stats.dcount.reshape(nc, ns)[:, 0]  # phone occurrences of each context
    d1 = stats.d1.reshape(nc, ns)
    d2 = stats.d2.reshape(nc, ns)
    timings["full_context_s"], cpu["full_context_s"] = time.time() - t2, time.process_time() - c2

    # Decision-tree clustering, MDL.
    t3, c3 = time.time(), time.process_time()
    answers = check_questions(questions, contexts, questions_path)
    unused = int((~answers.any(0)).sum())
    log(
        f"hsmm: {nc} full contexts from {n_inst} phones; {len(questions)} questions, "
        f"{len(questions) - unused} of them true of some training context"
    )
    trees, leaf_of = [], []
    tree_report = []
    for k in range(ns):
        tree, leaves, summary = build_tree(
            answers, occ[:, k], s1[:, k], s2[:, k], floor, config.mdl_factor, config.min_occupancy
        )
        trees.append(tree)
        leaf_of.append(leaves)
        tree_report.append(_tree_summary(f"state {k + 2}", summary, questions))
        log(f"hsmm: tree of state {k + 2}: {tree.num_leaves} leaves (MDL threshold {summary.threshold:.1f})")
    dtree, dleaves, dsummary = build_tree(
        answers,
        dcount,
        d1,
        d2,
        np.full(ns, config.duration_var_floor),
        config.mdl_factor,
        config.min_duration_occupancy,
    )
    tree_report.append(_tree_summary("duration", dsummary, questions))
    log(f"hsmm: duration tree: {dtree.num_leaves} leaves (MDL threshold {dsummary.threshold:.1f})")
    timings["clustering_s"], cpu["clustering_s"] = time.time() - t3, time.process_time() - c3

    # Tied models from the pooled statistics, then re-estimated.
    t4, c4 = time.time(), time.process_time()
    offs = np.cumsum([0] + [t.num_leaves for t in trees])
    total_leaves = int(offs[-1])
    pooled = Stats.zeros(total_leaves, dim, dtree.num_leaves * ns)
    for k in range(ns):
        rows = offs[k] + leaf_of[k]
        np.add.at(pooled.occ, rows, occ[:, k])
        np.add.at(pooled.s1, rows, s1[:, k])
        np.add.at(pooled.s2, rows, s2[:, k])
    rows = (dleaves[:, None] * ns + np.arange(ns)[None, :]).ravel()
    np.add.at(pooled.dcount, rows, np.repeat(dcount, ns))
    np.add.at(pooled.d1, rows, d1.ravel())
    np.add.at(pooled.d2, rows, d2.ravel())
    base_m = np.tile(global_mean, (total_leaves, 1))
    base_v = np.tile(global_var, (total_leaves, 1))
    init_dm = np.full(dtree.num_leaves * ns, float(dmean.mean()))
    init_dv = np.full(dtree.num_leaves * ns, float(dvar.mean()))
    tm, tv, tdm, tdv, _ = m_step(
        pooled, base_m, base_v, floor, init_dm, init_dv, config.duration_var_floor, lambda j: f"leaf {j}", log
    )
    leaf_rows = {
        c: (np.array([offs[k] + leaf_of[k][i] for k in range(ns)]), int(dleaves[i])) for i, c in enumerate(contexts)
    }

    def tied_models(u):
        rows = [leaf_rows[c] for c in u.contexts]
        m = np.concatenate([r[0] for r in rows])
        d = np.concatenate([r[1] * ns + np.arange(ns) for r in rows])
        return m, d

    if config.tied_passes:
        (tm, tv, tdm, tdv), _ = _reestimate(
            utts,
            (tm, tv, tdm, tdv),
            tied_models,
            (total_leaves, dtree.num_leaves * ns),
            config.tied_passes,
            config,
            floor,
            "tied re-estimation",
            lambda j: f"leaf {j}",
            history,
            log,
            progress,
        )
    timings["tied_s"], cpu["tied_s"] = time.time() - t4, time.process_time() - c4
    timings["total_s"], cpu["total_s"] = time.time() - t0, time.process_time() - c0
    model = HsmmModel(
        config,
        Path(questions_path).read_text(encoding="utf-8"),
        [q.name for q in questions],
        trees,
        dtree,
        tm,
        tv,
        offs[:-1].astype(np.int64),
        tdm.reshape(dtree.num_leaves, ns),
        tdv.reshape(dtree.num_leaves, ns),
        gv,
    )
    report = {
        "utterances": len(utts),
        "frames": int(sum(u.num_frames for u in utts)),
        "phones": n_inst,
        "contexts": nc,
        "questions": len(questions),
        "questions_true_of_training_contexts": len(questions) - unused,
        "leaves": {r["tree"]: r["leaves"] for r in tree_report},
        "total_state_leaves": total_leaves,
        "trees": tree_report,
        "history": history,
        "monophone_states_without_data": no_data,
        "timings": timings,
        "cpu_timings": cpu,
    }
    return model, report


def _reestimate(utts, params, models_of, sizes, passes, config, floor, stage, names, history, log, progress):
    """Passes of forward-backward and M-step over models whose states ``models_of(u)`` gives (output
    and duration rows, which are also the accumulators' rows). States left with no data are
    reported after the last pass. Returns the parameters and those states."""
    empty: list = []
    for it in range(1, passes + 1):
        stats = _e_step(
            utts,
            params,
            models_of,
            models_of,
            *sizes,
            config.boundary_margin,
            config.num_states,
            f"{stage} pass {it}",
            progress,
        )
        _report_pass(stats, history, stage, it, log)
        *params, empty = m_step(
            stats, *params[:2], floor, *params[2:], config.duration_var_floor, names, log if it == passes else None
        )
    return tuple(params), empty


def _report_pass(stats: Stats, history: list, stage: str, it: int, log) -> None:
    if not stats.frames:
        raise HsmmError(f"{stage} pass {it}: no utterance fits its phone windows")
    lpf = stats.loglik / stats.frames
    history.append({"stage": stage, "pass": it, "loglik_per_frame": lpf, "failed": len(stats.failed)})
    msg = f"hsmm: {stage}, pass {it}: log likelihood per frame {lpf:.3f}"
    if stats.failed:
        msg += f"; {len(stats.failed)} utterances fit no segmentation and were left out: {', '.join(stats.failed[:5])}"
    log(msg)


def _tree_summary(name: str, summary, questions) -> dict:
    top = sorted(summary.questions.items(), key=lambda kv: (-kv[1], kv[0]))[:8]
    return {
        "tree": name,
        "leaves": summary.leaves,
        "splits": summary.splits,
        "loglik_gain": summary.gain,
        "mdl_threshold": summary.threshold,
        "top_questions": [[questions[q].name, n] for q, n in top],
    }


# ---------------------------------------------------------------------------------------------------
# Generation


def fit_durations(mean: np.ndarray, var: np.ndarray, total: int | None) -> np.ndarray:
    """Integer state durations of one phone: the means (at least one frame each), or, given the
    phone's ``total`` frames, ``mean + rho var`` with the rho that makes them sum to it, rounded so
    that they sum to ``total`` exactly (states get none only when the phone has fewer frames than
    states)."""
    n = len(mean)
    if total is None:
        return np.maximum(np.rint(mean), 1).astype(np.int64)
    if total < 1:
        raise ValueError(f"a phone of {total} frames")
    rho = (total - mean.sum()) / var.sum()
    d = np.maximum(mean + rho * var, 1e-3)
    bounds = np.rint(np.cumsum(d) / d.sum() * total).astype(np.int64)
    bounds[-1] = total
    low = 1 if total >= n else 0
    for k in range(n):  # at least `low` frames per state, and room left for the states after
        prev = bounds[k - 1] if k else 0
        bounds[k] = min(max(bounds[k], prev + low), total - low * (n - 1 - k))
    return np.diff(np.concatenate([[0], bounds]))


def generate(model: HsmmModel, contexts: list[str], frames: np.ndarray | None = None, gv: bool | None = None):
    """Static trajectories (T, D) for phones ``contexts``; ``frames`` (each phone's frame count)
    keeps the given timing, None takes the duration tree's."""
    from vsynth.mlpg import mlpg

    states, dleaves = model.leaves([context_of(c) for c in contexts])
    durs = []
    for n in range(len(contexts)):
        total = None if frames is None else int(frames[n])
        durs.append(fit_durations(model.dur_means[dleaves[n]], model.dur_vars[dleaves[n]], total))
    rows = np.concatenate([np.repeat(states[n], durs[n]) for n in range(len(contexts))])
    if len(rows) < 2:
        raise HsmmError(f"the phones cover {len(rows)} frames")
    statics = mlpg(model.means[rows], model.variances[rows])
    if model.config.gv if gv is None else gv:
        mu = statics.mean(0)
        sd = np.sqrt(np.maximum(statics.var(0), 1e-12))
        statics = mu + (statics - mu) * np.sqrt(model.gv) / sd
    return statics, np.array([d.sum() for d in durs])

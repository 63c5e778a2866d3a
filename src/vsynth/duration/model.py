"""Phone duration model (stage 10): a feed-forward network from each phone's full-context label to
its duration, trained on the training set's forced alignments, after the duration DNNs of
Zen et al. (2013) and NNSVS.

Inputs, per phone, from its stage-6 label with everything derived from the video left out (the
``/A:`` DV field is cut before reading, so labels with or without a DV tier give the same inputs):
- the answers to the question file's questions (phone identity of LL/L/C/R/RR, phone classes);
- every numeric field after the quinphone (:data:`LABEL_FIELDS`: positions in syllable, word,
  phrase and utterance, counts, stress), with a flag where the field is ``x`` (not applicable); each
  position counted forwards or backwards from its unit's edge is capped at
  :data:`vsynth.features.generalise.EDGE_CAP`, and every field is clipped to its training range
  before it is z-normalised, so that a sentence longer than any in training reads as the longest
  one, its medial words as medial (:mod:`vsynth.features.generalise`).
Output: the duration in 10 ms frames, z-normalised. Silences and pauses are phones like any other,
so the sentence-initial and -final silences and the pauses get predicted durations too.
The baseline is each phone's training-set mean duration.
"""

from __future__ import annotations

import os
import re
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from vsynth.data.ctm import Segment
from vsynth.dnn.infer import Mlp, numpy_state
from vsynth.features.generalise import InputRange, cap_position
from vsynth.labels.classes import is_phone_question
from vsynth.labels.context import read_label_scps
from vsynth.labels.questions import parse_questions
from vsynth.phones import SHORT_PAUSE, SILENCE
from vsynth.utils.fileio import save_torch
from vsynth.utils.torchfile import load

HTK_PER_SECOND = 10_000_000
_DV_FIELD = re.compile(r"/A:[^/]*")
_LINE = re.compile(r"^(\d+) (\d+) (\S+)$")
_CENTRE = re.compile(r"^[^\^]+\^[^-]+-([^+]+)\+")


# The numeric fields of a phone label (vsynth.labels.context's format), in their order; the
# positions (_fwd, _bwd) count from their unit's start or end.
LABEL_FIELDS = (
    "phone_in_syl_fwd", "phone_in_syl_bwd",
    "syl_stress", "syl_phones", "syl_in_word_fwd", "syl_in_word_bwd", "syl_in_phrase_fwd", "syl_in_phrase_bwd",
    "word_syls", "word_in_phrase_fwd", "word_in_phrase_bwd",
    "phrase_syls", "phrase_words", "phrase_in_utt_fwd", "phrase_in_utt_bwd",
    "utt_syls", "utt_words", "utt_phrases",
)
_POSITIONS = np.array([n.endswith(("_fwd", "_bwd")) for n in LABEL_FIELDS])


class DurationError(ValueError):
    pass


@dataclass
class DurationConfig:
    """conf/duration.yaml states and documents every value."""

    RANGES = {
        "hidden_layers": "[0, inf)", "hidden_units": "[1, inf)", "dropout": "[0, 1)",
        "learning_rate": "(0, inf)", "batch_size": "[1, inf)", "max_epochs": "[1, inf)",
        "patience": "[1, inf)", "seed": "[0, inf)", "threads": "[1, inf)", "frame_rate": "(0, inf)",
        "min_frames": "[1, inf)",
    }

    hidden_layers: int
    hidden_units: int
    dropout: float
    learning_rate: float  # Adam
    batch_size: int
    max_epochs: int
    patience: int  # epochs without a better dev RMSE before stopping
    seed: int
    threads: int
    frame_rate: float  # frames per second of the durations (the labels' grid, 100)
    min_frames: int  # shortest phone placed
    ignore_fields: list[str]  # numeric label fields left out of the inputs (LABEL_FIELDS' names)


def load_duration_config(path) -> DurationConfig:
    from vsynth.utils.config import load_dataclass

    config = load_dataclass(DurationConfig, path)
    if config.min_frames < 1 or config.frame_rate <= 0 or config.max_epochs < 1:
        raise ValueError(f"{path}: need min_frames >= 1, frame_rate > 0 and max_epochs >= 1")
    unknown = sorted(set(config.ignore_fields) - set(LABEL_FIELDS))
    if unknown:
        raise ValueError(
            f"{path}: ignore_fields: no label field {', '.join(unknown)} (known: {', '.join(LABEL_FIELDS)})"
        )
    return config


@dataclass
class Utterance:
    utt: str
    labels: list[str]  # full-context labels, DV field removed
    starts: np.ndarray  # HTK units
    ends: np.ndarray

    @property
    def phones(self) -> list[str]:
        return [_CENTRE.match(lab).group(1) for lab in self.labels]


def read_label_file(utt: str, path: str | os.PathLike) -> Utterance:
    return label_utterance(utt, Path(path).read_text(encoding="utf-8").splitlines(), path)


def label_utterance(utt: str, lines: list[str], where: str | os.PathLike = "labels") -> Utterance:
    """The :class:`Utterance` of an utterance's phone-label lines (stage 6's format)."""
    starts, ends, labels = [], [], []
    for n, line in enumerate(lines, 1):
        m = _LINE.match(line.strip())
        if not m or not _CENTRE.match(m.group(3)):
            raise DurationError(f"utterance {utt}: {where}:{n}: not a full-context label line: '{line}'")
        starts.append(int(m.group(1)))
        ends.append(int(m.group(2)))
        labels.append(_DV_FIELD.sub("", m.group(3)))
    if not labels:
        raise DurationError(f"utterance {utt}: {where} has no labels")
    return Utterance(utt, labels, np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64))


def read_label_dir(label_dir) -> dict[str, Utterance]:
    return {u: read_label_file(u, p) for u, (p, _) in sorted(read_label_scps(label_dir).items())}


def durations(u: Utterance, rate: float) -> np.ndarray:
    return (u.ends - u.starts) * rate / HTK_PER_SECOND


class Featuriser:
    """Label -> input vector: the answers to the phone questions (classes and identities; the
    positions and counts come in as numbers), then the numeric fields (positions from an edge
    capped) with their not-applicable flags."""

    def __init__(self, questions_path: str | os.PathLike, ignore_fields=()):
        self.questions = [
            q
            for q in parse_questions(questions_path)
            if is_phone_question(q.name) and not any("/A:" in p for p in q.patterns)
        ]
        self.kept = np.array([n not in ignore_fields for n in LABEL_FIELDS])
        self.names = tuple(n for n, k in zip(LABEL_FIELDS, self.kept) if k)  # the numeric inputs

    @staticmethod
    def numeric_fields(label: str) -> list[str]:
        return re.findall(r"[0-9]+|x", label[label.index("@") :])

    @property
    def numeric_columns(self) -> slice:
        """The columns of :meth:`raw` that hold the numeric fields' values (then come their flags)."""
        return slice(len(self.questions), len(self.questions) + len(self.names))

    def raw(self, labels: list[str], where: str) -> np.ndarray:
        rows = []
        for lab in labels:
            fields = self.numeric_fields(lab)
            if len(fields) != len(LABEL_FIELDS):
                raise DurationError(
                    f"{where}: label '{lab}' has {len(fields)} numeric fields, expected {len(LABEL_FIELDS)}"
                )
            answers = [float(q(lab)) for q in self.questions]
            values = np.array([0.0 if f == "x" else float(f) for f in fields])
            values[_POSITIONS] = cap_position(values[_POSITIONS])
            flags = np.array([float(f == "x") for f in fields])
            rows.append(answers + list(values[self.kept]) + list(flags[self.kept]))
        return np.array(rows, dtype=np.float32)


def _mlp(config: DurationConfig, dim: int):
    import torch.nn as nn

    layers, d = [], dim
    for _ in range(config.hidden_layers):
        layers += [nn.Linear(d, config.hidden_units), nn.ReLU(), nn.Dropout(config.dropout)]
        d = config.hidden_units
    layers.append(nn.Linear(d, 1))
    return nn.Sequential(*layers)


@dataclass
class DurationModel:
    config: DurationConfig
    questions_path: str
    mean: np.ndarray  # input normalisation (1 for the binary answers' std, 0 mean)
    std: np.ndarray
    target_mean: float
    target_std: float
    phone_means: dict[str, float]  # the baseline, frames
    net: object  # the torch module when trained, a vsynth.dnn.infer.Mlp when loaded
    numeric_range: InputRange  # the numeric fields' training range (LABEL_FIELDS, positions capped)

    def featuriser(self) -> Featuriser:
        return Featuriser(self.questions_path, self.config.ignore_fields)

    @cached_property
    def forward(self):
        """The network's forward pass in numpy (:class:`vsynth.dnn.infer.Mlp`; a trained torch
        module's weights converted once)."""

        return self.net if isinstance(self.net, Mlp) else Mlp(numpy_state(self.net))

    def predict(self, u: Utterance, featuriser: Featuriser | None = None) -> tuple[np.ndarray, np.ndarray, str]:
        """Each phone's duration (frames), the mask of the phones whose inputs lay outside the
        training range (clipped into it), and which inputs those were, for a warning ("" if none)."""
        f = self.featuriser() if featuriser is None else featuriser
        raw = f.raw(u.labels, f"utterance {u.utt}")
        x, outside = clip_numerics(f, raw, self.numeric_range)
        z = self.forward((x - self.mean) / self.std)[:, 0]
        detail = self.numeric_range.outside(raw[:, f.numeric_columns], f.names) if outside.any() else ""
        return np.maximum(z * self.target_std + self.target_mean, self.config.min_frames), outside, detail

    def predict_frames(self, u: Utterance, featuriser: Featuriser | None = None) -> np.ndarray:
        return self.predict(u, featuriser)[0]

    def baseline_frames(self, u: Utterance) -> np.ndarray:
        overall = float(np.mean(list(self.phone_means.values())))
        return np.array([self.phone_means.get(p, overall) for p in u.phones])

    def save(self, path) -> None:
        save_torch(
            {
                "config": asdict(self.config),
                "questions": Path(self.questions_path).read_text(encoding="utf-8"),
                "mean": self.mean,
                "std": self.std,
                "target": [self.target_mean, self.target_std],
                "phone_means": self.phone_means,
                "numeric_low": self.numeric_range.low,
                "numeric_high": self.numeric_range.high,
                "state": self.net.state_dict(),
            },
            path,
        )


def load_duration_model(path, work_dir: str | os.PathLike) -> DurationModel:
    """The model saved in ``path`` (read without torch: prediction runs the network forwards only);
    its question file is written into ``work_dir``."""

    obj = load(path)
    if "numeric_low" not in obj:
        raise DurationError(
            f"{path}: a duration model without its inputs' training range (written before issue 39); retrain it "
            "(stage 10)"
        )
    config = DurationConfig(**obj["config"])
    q = Path(work_dir) / "questions.hed"
    if not q.is_file() or q.read_text(encoding="utf-8") != obj["questions"]:
        q.write_text(obj["questions"], encoding="utf-8")
    net = Mlp(obj["state"], str(path))
    if net.in_dim != len(obj["mean"]) or len(net.layers) != config.hidden_layers + 1:
        raise DurationError(f"{path}: the network's layers do not match its config and its {len(obj['mean'])} inputs")
    return DurationModel(
        config, str(q), obj["mean"], obj["std"], *obj["target"], obj["phone_means"], net,
        InputRange(obj["numeric_low"], obj["numeric_high"]),
    )


def clip_numerics(f: Featuriser, x: np.ndarray, numeric_range: InputRange) -> tuple[np.ndarray, np.ndarray]:
    """``x`` (:meth:`Featuriser.raw` rows) with its numeric fields clipped to ``numeric_range``, and
    the mask of rows that had one outside."""
    x = x.copy()
    x[:, f.numeric_columns], outside = numeric_range.clip(x[:, f.numeric_columns])
    return x, outside


def train(
    config: DurationConfig, questions_path, train_utts: dict[str, Utterance], dev_utts: dict[str, Utterance], log=print
):
    import torch

    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    feat = Featuriser(questions_path, config.ignore_fields)
    x_tr = np.concatenate([feat.raw(u.labels, f"utterance {u.utt}") for u in train_utts.values()])
    y_tr = np.concatenate([durations(u, config.frame_rate) for u in train_utts.values()]).astype(np.float32)
    numeric_range = InputRange.fit(x_tr[:, feat.numeric_columns])
    x_dv = np.concatenate([feat.raw(u.labels, f"utterance {u.utt}") for u in dev_utts.values()])
    x_dv = clip_numerics(feat, x_dv, numeric_range)[0]
    y_dv = np.concatenate([durations(u, config.frame_rate) for u in dev_utts.values()]).astype(np.float32)
    nq = len(feat.questions)
    mean, std = x_tr.mean(0), x_tr.std(0)
    mean[:nq], std[:nq] = 0.0, 1.0  # answers stay 0/1
    std[std < 1e-6] = 1.0
    tm, ts = float(y_tr.mean()), float(y_tr.std() or 1.0)
    phone_sums: dict[str, list[float]] = {}
    for u in train_utts.values():
        for p, d in zip(u.phones, durations(u, config.frame_rate)):
            phone_sums.setdefault(p, []).append(float(d))
    phone_means = {p: float(np.mean(v)) for p, v in sorted(phone_sums.items())}
    net = _mlp(config, x_tr.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    xt, yt = torch.from_numpy((x_tr - mean) / std), torch.from_numpy((y_tr - tm) / ts)
    xd = torch.from_numpy((x_dv - mean) / std)
    best, best_state, stale, history = np.inf, None, 0, []
    for epoch in range(1, config.max_epochs + 1):
        net.train()
        order = torch.from_numpy(rng.permutation(len(xt)))
        for i in range(0, len(order), config.batch_size):
            idx = order[i : i + config.batch_size]
            opt.zero_grad()
            loss = torch.mean((net(xt[idx])[:, 0] - yt[idx]) ** 2)
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            pred = np.maximum(net(xd).numpy()[:, 0] * ts + tm, config.min_frames)
        rmse = float(np.sqrt(np.mean((pred - y_dv) ** 2)) * 1000 / config.frame_rate)
        history.append(rmse)
        log(f"duration: epoch {epoch}: dev RMSE {rmse:.1f} ms")
        if rmse < best - 1e-6:
            best, stale = rmse, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            stale += 1
            if stale >= config.patience:
                break
    net.load_state_dict(best_state)
    model = DurationModel(config, str(questions_path), mean, std, tm, ts, phone_means, net, numeric_range)
    return model, {"epochs": len(history), "dev_rmse_ms": history, "best_dev_rmse_ms": best}


# --- evaluation -----------------------------------------------------------------------------------


def _figures(pred: list[np.ndarray], ref: list[np.ndarray], speech: list[np.ndarray], rate: float) -> dict:
    ms = 1000.0 / rate
    p, r, s = np.concatenate(pred), np.concatenate(ref), np.concatenate(speech)
    totals = np.array([[a.sum(), b.sum()] for a, b in zip(pred, ref)]) * ms
    return {
        "phones": int(len(r)),
        "rmse_ms": float(np.sqrt(np.mean((p - r) ** 2)) * ms),
        "correlation": float(np.corrcoef(p, r)[0, 1]),
        "rmse_ms_speech": float(np.sqrt(np.mean((p[s] - r[s]) ** 2)) * ms),
        "correlation_speech": float(np.corrcoef(p[s], r[s])[0, 1]),
        "total_abs_error_ms": float(np.mean(np.abs(totals[:, 0] - totals[:, 1]))),
        "total_abs_error_pct": float(np.mean(np.abs(totals[:, 0] - totals[:, 1]) / totals[:, 1]) * 100),
        "total_error_ms": float(np.mean(totals[:, 0] - totals[:, 1])),
    }


def evaluate(model: DurationModel, utts: dict[str, Utterance]) -> dict:
    """RMSE (ms) and correlation of the phone durations, over all phones and over speech phones only
    (no sil/sp), and the error of each utterance's total duration, for the model and the baseline."""
    feat = model.featuriser()
    rate = model.config.frame_rate
    refs = [durations(u, rate) for u in utts.values()]
    speech = [np.array([p not in (SILENCE, SHORT_PAUSE) for p in u.phones]) for u in utts.values()]
    dnn = [model.predict_frames(u, feat) for u in utts.values()]
    base = [model.baseline_frames(u) for u in utts.values()]
    return {
        "utterances": len(utts),
        "dnn": _figures(dnn, refs, speech, rate),
        "baseline": _figures(base, refs, speech, rate),
    }


def time_utterance(
    model: DurationModel, u: Utterance, phones: list[Segment], words: list[Segment], featuriser: Featuriser
) -> tuple[list[Segment], list[Segment], np.ndarray, str]:
    """The front end's untimed phones and words of ``u`` timed by the model: a pause keeps at least
    its untimed length (the front end's floor), a word spans its phones. Returns the timed phones,
    the timed words, the mask of phones whose inputs were clipped to the training range and which
    inputs those were (:meth:`DurationModel.predict`)."""
    if u.phones != [s.symbol for s in phones]:
        raise DurationError(f"utterance {u.utt}: its labels and its untimed phones name different phones")
    floors = np.array([s.end - s.start if s.symbol == SHORT_PAUSE else 0.0 for s in phones])
    frames, outside, detail = model.predict(u, featuriser)
    timed = timed_segments(u.phones, frames, floors, model.config.frame_rate)
    new_words = []
    for w in words:
        idx = [i for i, s in enumerate(phones) if s.start >= w.start - 1e-6 and s.end <= w.end + 1e-6]
        if not idx:
            raise DurationError(f"utterance {u.utt}: word '{w.symbol}' covers no phone")
        new_words.append(Segment(timed[idx[0]].start, timed[idx[-1]].end, w.symbol))
    return timed, new_words, outside, detail


def timed_segments(phones: list[str], frames: np.ndarray, floors: np.ndarray, rate: float) -> list[Segment]:
    """Segments laid end to end from predicted durations (frames), each at least its floor (s), with
    cumulative rounding to the frame grid so that rounding never drifts."""
    durs = np.maximum(np.asarray(frames, dtype=float), np.asarray(floors, dtype=float) * rate)
    ends = np.round(np.cumsum(durs)).astype(int)
    ends = np.maximum(ends, np.arange(1, len(ends) + 1))  # at least one frame each
    ends = np.maximum.accumulate(ends)
    for i in range(1, len(ends)):
        ends[i] = max(ends[i], ends[i - 1] + 1)
    starts = np.concatenate([[0], ends[:-1]])
    return [Segment(s / rate, e / rate, p) for p, s, e in zip(phones, starts, ends)]

"""Bilabial closures a synthesis commits to (issue 41; docs/fidelity.md, "Lips that close and open").

The speaker closes some bilabials and not others: 13% of GRID s1's 1,054 training /p b m/ shut the
lips inside the phone (80% of the utterance-initial /p/, 0-8% of the /b/ of "bin", "by", "blue").
A network trained on the squared error predicts the mean of the two, a half-open mouth, and closes
none. This post-filter commits each bilabial of a synthesis to one of the two:

- a *gate*, a logistic regression on what a synthesis knows of the bilabial (the phone, the kind of
  phone before and after it: utterance edge, silence, vowel or consonant; its duration), trained on
  the training track's closures (the smallest aperture inside the phone under
  :data:`~vsynth.aam.articulation.CLOSURE_RATIO` of the width), gives it the probability ``p`` that
  the lips close;
- at a bilabial with ``p`` over the threshold the *closure target* (the training closures' AAM
  vectors as an offset from their utterance's mean, added to the synthesis' own mean) is blended in
  with ``weight * g(t)``, ``g`` a Gaussian at the phone's centre ``width`` of its duration wide;
- at the others the synthesis is taken as the mixture mean ``p c + (1 - p) o`` of a closure ``c``
  and an opening ``o``, and moved to ``o``: by ``commit * g(t) * p / (1 - p)`` away from the closure
  target. Without it, the closed bilabials pull the class's mean aperture under the speaker's.

Threshold, weight, width and commit are conf/closures.yaml's, chosen on dev. The phones come from
the same per-frame inputs the network reads (:func:`phones_from_compact`), so the recipe's
syntheses and the package's are filtered alike.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass

import numpy as np

from vsynth.aam.articulation import CLOSURE_RATIO, PHONE_CLASSES, aperture_width
from vsynth.data.ctm import Segment
from vsynth.phones import PHONES, SHORT_PAUSE, SILENCE, VOWELS

BILABIALS = tuple(PHONE_CLASSES["bilabials"])
KINDS = ("edge", "sil", "vowel", "cons")
FEATURE_NAMES = (*(f"is_{p}" for p in BILABIALS), *(f"before_{k}" for k in KINDS), *(f"after_{k}" for k in KINDS),
                 "duration_s")
MIN_CLOSURES = 5  # fewer closed training bilabials than this: the filter stays off (nothing to learn)


@dataclass
class ClosureSettings:
    """conf/closures.yaml: the gate and the blend (documented there)."""

    RANGES = {"threshold": "(0, 1)", "weight": "[0, 1]", "width": "(0, inf)", "commit": "[0, inf)", "l2": "(0, inf)"}
    POSITIONS = ("centre", "learnt")

    threshold: float
    weight: float
    width: float
    commit: float
    l2: float = 1.0
    position: str = "centre"  # where in the phone the blend is centred: its centre, or where training closed


def load_settings(path: str | os.PathLike) -> ClosureSettings:
    from vsynth.utils.config import ConfigError, load_dataclass

    settings = load_dataclass(ClosureSettings, path)
    if settings.position not in ClosureSettings.POSITIONS:
        raise ConfigError(f"{path}: setting 'position' must be one of {', '.join(ClosureSettings.POSITIONS)}, "
                          f"got {settings.position!r}")
    return settings


def _kind(symbol: str | None) -> str:
    if symbol is None:
        return "edge"
    return "sil" if symbol in (SILENCE, SHORT_PAUSE) else "vowel" if symbol in VOWELS else "cons"


def token_features(phones: list[Segment], i: int) -> np.ndarray:
    """The gate's inputs of the bilabial ``phones[i]`` (:data:`FEATURE_NAMES`)."""
    s = phones[i]
    before = _kind(phones[i - 1].symbol if i > 0 else None)
    after = _kind(phones[i + 1].symbol if i + 1 < len(phones) else None)
    return np.array([*(s.symbol == p for p in BILABIALS), *(before == k for k in KINDS),
                     *(after == k for k in KINDS), s.end - s.start], float)


def bilabials(phones: list[Segment]) -> list[int]:
    return [i for i, s in enumerate(phones) if s.symbol in BILABIALS]


def bilabial_minima(tracks: dict[str, np.ndarray], phones: dict[str, list[Segment]], to_points,
                    rate: float) -> list[tuple[str, int, float, np.ndarray]]:
    """Each bilabial of the tracks (utterance, its phone index, the smallest aperture/width inside
    it, the AAM vector of that frame); ``to_points`` maps AAM vectors to their 34 landmarks."""
    return [m[:4] for m in _minima(tracks, phones, to_points, rate)]


def _minima(tracks, phones, to_points, rate: float) -> list[tuple[str, int, float, np.ndarray, float]]:
    """:func:`bilabial_minima`, each with where its most closed frame lies in the phone (the frame's
    centre as a share of the phone's frames)."""
    out = []
    for utt, m in tracks.items():
        for i in bilabials(phones.get(utt, [])):
            s = phones[utt][i]
            a = int(s.start * rate)
            seg = m[a:max(int(s.end * rate), a + 1)]
            if not len(seg):
                continue
            ap, width = aperture_width(to_points(seg))
            k = int(np.argmin(ap / width))
            out.append((utt, i, float(ap[k] / width[k]), np.asarray(seg[k], float), (k + 0.5) / len(seg)))
    return out


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1.0, iters: int = 50):
    """(mean, scale, coefficients) of an L2-penalised logistic regression by Newton's method, the
    inputs standardised on ``x`` (the intercept first, unpenalised)."""
    mu, sd = x.mean(0), x.std(0) + 1e-9
    z = np.column_stack([np.ones(len(x)), (x - mu) / sd])
    beta = np.zeros(z.shape[1])
    pen = np.full(z.shape[1], l2)
    pen[0] = 0.0
    for _ in range(iters):
        p = 1 / (1 + np.exp(-z @ beta))
        grad = z.T @ (p - y) + pen * beta
        hess = (z * (p * (1 - p))[:, None]).T @ z + np.diag(pen)
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.abs(step).max() < 1e-8:
            break
    return mu, sd, beta


@dataclass
class Closures:
    """A fitted filter (:func:`fit`); ``enabled`` false where training had too few closures."""

    settings: ClosureSettings
    mean: np.ndarray  # the gate's input standardisation
    scale: np.ndarray
    beta: np.ndarray  # intercept, then one coefficient per FEATURE_NAMES
    target: np.ndarray  # the closure target: the training closures' offset from their utterance's mean
    enabled: bool
    summary: dict  # what training showed (counts, the gate on the training set)
    # where inside the phone the training closures' most closed frame lies (a share of its duration,
    # the median): at an utterance's first phone, and at the others
    positions: tuple[float, float] = (0.5, 0.5)

    def centre(self, phones: list[Segment], i: int) -> float:
        """Where the blend of ``phones[i]`` is centred (seconds): the phone's centre, or with
        ``position: learnt`` where the training closures lie in such a phone."""
        s = phones[i]
        if self.settings.position == "centre":
            return 0.5 * (s.start + s.end)
        return s.start + self.positions[0 if i == 0 else 1] * (s.end - s.start)

    def probability(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, float))
        return 1 / (1 + np.exp(-np.column_stack([np.ones(len(x)), (x - self.mean) / self.scale]) @ self.beta))

    def apply(self, aam: np.ndarray, phones: list[Segment], rate: float) -> np.ndarray:
        """The static trajectory ``aam`` (T, D) with each bilabial of ``phones`` committed to a
        closure or an opening (the module's description); the same array where the filter is off
        or there is no bilabial."""
        idx = bilabials(phones)
        if not self.enabled or not idx or not len(aam):
            return aam
        st = self.settings
        m = np.array(aam, np.float64)
        goal = self.target + m.mean(0)
        t = np.arange(len(m))
        probs = self.probability(np.array([token_features(phones, i) for i in idx]))
        for i, p in zip(idx, probs):
            s = phones[i]
            c = self.centre(phones, i) * rate
            g = np.exp(-0.5 * ((t - c) / max(st.width * (s.end - s.start) * rate, 1.0)) ** 2)[:, None]
            here = m[min(int(c), len(m) - 1)]
            if p >= st.threshold:
                m += st.weight * g * (goal - here)
            elif st.commit:
                m += st.commit * (p / (1 - p)) * g * (here - goal)
        return m.astype(np.asarray(aam).dtype, copy=False)

    def save(self, path: str | os.PathLike) -> None:
        from vsynth.utils.fileio import atomic_path

        info = {"settings": asdict(self.settings), "enabled": self.enabled, "summary": self.summary,
                "features": list(FEATURE_NAMES), "positions": list(self.positions)}
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, mean=self.mean, scale=self.scale, beta=self.beta, target=self.target,
                     info=np.array(json.dumps(info, sort_keys=True)))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Closures:
        with np.load(path, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            if info.get("features") != list(FEATURE_NAMES):
                raise ValueError(f"{path}: a closure filter of other gate inputs ({info.get('features')})")
            return cls(ClosureSettings(**info["settings"]), z["mean"], z["scale"], z["beta"], z["target"],
                       bool(info["enabled"]), info["summary"], tuple(info.get("positions", (0.5, 0.5))))


def fit(tracks: dict[str, np.ndarray], phones: dict[str, list[Segment]], to_points, rate: float,
        settings: ClosureSettings) -> Closures:
    """The filter of a training set: its tracks (static AAM vectors at ``rate``), their phones."""
    minima = _minima(tracks, phones, to_points, rate)
    dim = next(iter(tracks.values())).shape[1] if tracks else 0
    x = np.array([token_features(phones[utt], i) for utt, i, *_ in minima]).reshape(-1, len(FEATURE_NAMES))
    y = np.array([r < CLOSURE_RATIO for _, _, r, _, _ in minima], float)
    closed = int(y.sum())
    summary = {"bilabials": len(y), "closed": closed}
    n = len(FEATURE_NAMES)
    if closed < MIN_CLOSURES:
        summary["off"] = (f"{closed} of {len(y)} training bilabials close: too few for a closure target (at least "
                          f"{MIN_CLOSURES} are needed)")
        return Closures(settings, np.zeros(n), np.ones(n), np.zeros(n + 1), np.zeros(dim), False, summary)
    means = {utt: np.asarray(m, float).mean(0) for utt, m in tracks.items()}
    target = np.mean([v - means[utt] for (utt, _, _, v, _), c in zip(minima, y) if c], 0)
    where = {True: [], False: []}  # the most closed frame's place in its phone, first phones apart
    for (_, i, _, _, k), c in zip(minima, y):
        if c:
            where[i == 0].append(k)
    positions = tuple(float(np.median(where[first])) if where[first] else 0.5 for first in (True, False))
    summary["positions"] = [round(p, 3) for p in positions]
    if closed == len(y):  # one class: the gate is the prior, every bilabial closes
        share = (closed + 0.5) / (len(y) + 1)
        mu, sd, beta = np.zeros(n), np.ones(n), np.r_[np.log(share / (1 - share)), np.zeros(n)]
        summary["gate"] = "constant: every training bilabial closes"
    else:
        mu, sd, beta = fit_logistic(x, y, settings.l2)
    model = Closures(settings, mu, sd, beta, target, True, summary, positions)
    chosen = model.probability(x) >= settings.threshold
    summary.update(gated=int(chosen.sum()), gated_closed=int(y[chosen].sum()),
                   precision=float(y[chosen].mean()) if chosen.any() else 0.0,
                   recall=float(y[chosen].sum() / closed))
    return model


def phones_from_compact(ids: np.ndarray, numerics: np.ndarray, rate: float) -> list[Segment]:
    """The phone segments of an utterance's compact inputs (stage 7's ``ids`` and ``numerics``, the
    network's): a phone runs while its frames count down to its end (``ph_span``), and starts where
    they do not."""
    from vsynth.features.frames import NUM_INDEX

    ph, span = np.asarray(ids)[:, 0], np.asarray(numerics)[:, NUM_INDEX["ph_span"]]
    n = len(ph)
    if not n:
        return []
    starts = np.flatnonzero(np.r_[True, (ph[1:] != ph[:-1]) | (span[1:] != span[:-1] - 1)])
    ends = np.r_[starts[1:], n]
    return [Segment(a / rate, b / rate, PHONES[int(ph[a])]) for a, b in zip(starts, ends)]

"""Study (not a test; docs/fidelity.md, issue 41): closure targets blended in only at the bilabials a
classifier expects to close. tests/bench/closure_targets.py blends one closed target in at every
bilabial and finds the speaker "closes some bilabials and not others": all alike close, or none.
Here a logistic regression, trained on data/train's track, gives each bilabial the probability that
the lips close inside it (its smallest aperture under 5% of the width) from what a synthesis knows:
the phone, the phones before and after it (silence, utterance start or end, vowel, consonant), its
duration and its place in its word. The target (closure_targets.closure_target) is blended in at a
bilabial whose probability is over a threshold, with weight w * g(t) as there. Threshold, weight and
width are chosen on dev; test is beside. Run in a finished recipe dir:
  python tests/bench/closure_gate.py [--system exp/dnn_D_blstm_mge]
Prints the classifier's dev figures, then per setting the correlation, the RMSE with means removed and
the bilabials' aperture ratio and closed share against the reference's, dev and test."""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closure_targets import (  # noqa: E402
    BILABIALS,
    RATE,
    bilabial_minima,
    closure_target,
    score_cells,
    shape_model,
)

from vsynth.aam.articulation import CLOSURE_RATIO, articulation  # noqa: E402
from vsynth.data.ctm import read_ctm  # noqa: E402
from vsynth.utils.kaldi_io import load_scp  # noqa: E402

VOWELS = set("aa ae ah ao aw ay eh er ey ih iy ow oy uh uw".split())
SILENCE = {"sil", "sp", "spn"}


def _kind(symbol: str | None) -> str:
    if symbol is None:
        return "edge"
    return "sil" if symbol in SILENCE else "vowel" if symbol in VOWELS else "cons"


def token_features(phones: list, words: list, i: int) -> np.ndarray:
    """One bilabial's inputs: phone (p, b, m), the kind of the phone before and after (utterance edge,
    silence, vowel, consonant), its duration (s) and whether it starts or ends its word."""
    s = phones[i]
    prev = _kind(phones[i - 1].symbol if i > 0 else None)
    nxt = _kind(phones[i + 1].symbol if i + 1 < len(phones) else None)
    w = next((w for w in words if w.start - 1e-3 <= s.start < w.end), None)
    starts = float(w is None or abs(w.start - s.start) < 1e-3)
    ends = float(w is None or abs(w.end - s.end) < 1e-3)
    kinds = ("edge", "sil", "vowel", "cons")
    return np.array([s.symbol == "p", s.symbol == "b", s.symbol == "m",
                     *[prev == k for k in kinds], *[nxt == k for k in kinds],
                     s.end - s.start, starts, ends], float)


def tokens(phones: dict, words: dict) -> dict:
    out = {}
    for utt, ph in phones.items():
        out[utt] = [(i, token_features(ph, words.get(utt, []), i)) for i, s in enumerate(ph) if s.symbol in BILABIALS]
    return out


def closed_labels(feats: dict, phones: dict, toks: dict, to_points) -> tuple[np.ndarray, np.ndarray]:
    """Each bilabial's inputs and whether the track closes the lips inside it."""
    closed = {(utt, i): r < CLOSURE_RATIO for utt, i, r, _ in bilabial_minima(feats, phones, to_points)}
    x, y = [], []
    for utt in feats:
        for i, f in toks.get(utt, []):
            if (utt, i) in closed:
                x.append(f)
                y.append(float(closed[(utt, i)]))
    return np.array(x), np.array(y)


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1.0):
    """The gate's probabilities as a function: vsynth.aam.closures.fit_logistic's regression."""
    from vsynth.aam.closures import fit_logistic as fit

    mu, sd, beta = fit(x, y, l2)
    return lambda q: 1 / (1 + np.exp(-np.column_stack([np.ones(len(q)), (q - mu) / sd]) @ beta))


def relative_target(feats: dict, phones: dict, to_points) -> np.ndarray:
    """The training bilabials' closed frames as an offset from their utterance's mean AAM vector (the
    level a synthesis cannot know: head position, session), to be added to the synthesis' own mean."""
    means = {utt: m.mean(0) for utt, m in feats.items()}
    return np.mean([v - means[utt] for utt, _, r, v in bilabial_minima(feats, phones, to_points)
                    if r < CLOSURE_RATIO], 0)


def open_target(feats: dict, phones: dict, toks: dict, prob, threshold: float) -> np.ndarray:
    """The centre frames of the training bilabials the classifier does not expect to close, as an
    offset from their utterance's mean (the class the gate leaves open)."""
    offsets = []
    for utt, m in feats.items():
        ph, ts = phones.get(utt, []), toks.get(utt, [])
        if not ts:
            continue
        for (i, _), p in zip(ts, prob(np.array([f for _, f in ts]))):
            if p < threshold:
                c = min(int(0.5 * (ph[i].start + ph[i].end) * RATE), len(m) - 1)
                offsets.append(m[c] - m.mean(0))
    return np.mean(offsets, 0)


def blend_gated(syn: dict, phones: dict, toks: dict, prob, target, threshold: float, weight: float, width: float,
                relative: bool = False, opened=None, open_weight: float = 0.0):
    out = {}
    for utt, m in syn.items():
        m = np.array(m, float)
        mean = m.mean(0)
        goal = target + mean if relative else target
        t = np.arange(len(m))
        ph = phones.get(utt, [])
        ts = toks.get(utt, [])
        ps = prob(np.array([f for _, f in ts])) if ts else []
        for (i, _), p in zip(ts, ps):
            if p < threshold and not open_weight:
                continue
            s = ph[i]
            c = 0.5 * (s.start + s.end) * RATE
            g = np.exp(-0.5 * ((t - c) / max(width * (s.end - s.start) * RATE, 1.0)) ** 2)[:, None]
            here = m[min(int(c), len(m) - 1)]
            m = m + (weight * g * (goal - here) if p >= threshold else open_weight * g * (opened + mean - here))
        out[utt] = m
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="exp/dnn_D_blstm_mge", help="a model dir with synth/<set>/feats.scp")
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.3, 0.4, 0.5, 0.6])
    parser.add_argument("--weights", nargs="+", type=float, default=[0.7, 0.8, 1.0])
    parser.add_argument("--widths", nargs="+", type=float, default=[0.3, 0.5])
    parser.add_argument("--open-weights", nargs="+", type=float, default=[0.0],
                        help="also blend the bilabials the gate leaves open towards their class's centre frame")
    parser.add_argument("--relative", action="store_true",
                        help="the target as an offset from the utterance's mean, added to the synthesis' own mean")
    args = parser.parse_args()
    model, pose, to_points = shape_model()
    data = {}
    for name in ("train", "dev", "test"):
        ph, wd = read_ctm(f"data/{name}/phones.ctm"), read_ctm(f"data/{name}/words.ctm")
        data[name] = (load_scp(f"data/{name}/feats.scp"), ph, tokens(ph, wd))
    feats, ph, toks = data["train"]
    target, count, share = closure_target(feats, ph, to_points)
    if args.relative:
        target = relative_target(feats, ph, to_points)
    x, y = closed_labels(feats, ph, toks, to_points)
    prob = fit_logistic(x, y)
    print(f"target: the mean of {count} closed frames; {100 * share:.1f}% of {len(y)} training bilabials close")
    for name in ("dev", "test"):
        xd, yd = closed_labels(*data[name], to_points)
        pd = prob(xd)
        for th in args.thresholds:
            sel = pd >= th
            precision, recall = yd[sel].mean() if sel.any() else 0.0, yd[sel].sum() / max(yd.sum(), 1)
            print(f"{name}: threshold {th:g}: {sel.sum()} of {len(yd)} chosen, {int(yd[sel].sum())} of them close "
                  f"(precision {precision:.2f}, recall {recall:.2f})")
    print("| set | threshold | weight | width | open weight | correlation | RMSE, means removed | landmarks (px) | "
          "bilabials: ratio / reference's | closed / reference's |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in ("dev", "test"):
        ref, phones, tk = data[name]
        syn = load_scp(f"{args.system}/synth/{name}/feats.scp")
        r = articulation(ref, phones, RATE, to_points)["bilabials"]
        settings = [(1.1, 0.0, args.widths[0], 0.0)] + [(t, w, d, o) for t in args.thresholds for w in args.weights
                                                       for d in args.widths for o in args.open_weights]
        for th, weight, width, ow in settings:
            opened = open_target(feats, ph, toks, prob, th) if ow else None
            out = blend_gated(syn, phones, tk, prob, target, th, weight, width, args.relative, opened, ow)
            print(f"| {name} | {'none' if th > 1 else f'{th:g}'} | {weight:g} | {width:g} | {ow:g} | "
                  f"{score_cells(ref, out, phones, r, model, pose, to_points)}")


if __name__ == "__main__":
    main()

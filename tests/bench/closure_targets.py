"""Study (not a test; docs/fidelity.md, issue 41): closure targets learnt from the training set's
bilabials, blended into a synthesis at each bilabial of its phone timings, against the closed share
and the correlation they cost. The target is the mean AAM vector of the training bilabials' most
closed frames (the frame of the smallest aperture/width inside each /p b m/ of data/train's track)
that the track shows closed (under 5% of the width); each bilabial of a synthesised utterance adds
w * g(t) * (target - c(centre)), g a Gaussian at the phone's centre whose width is a share of the
phone's duration. Run in a finished recipe dir:
  python tests/bench/closure_targets.py [--system exp/dnn_D_blstm_mge] [--sets dev test]
Prints, per set, weight and width, the correlation, the RMSE with means removed, the landmark error
(px) and the bilabials' aperture ratio and closed share against the reference's."""

import argparse

import numpy as np

from vsynth.aam.articulation import CLOSURE_RATIO, PHONE_CLASSES, articulation
from vsynth.aam.background import load_background
from vsynth.aam.model import AAM
from vsynth.data.ctm import read_ctm
from vsynth.scoring.score import landmarks, system_scores
from vsynth.utils.kaldi_io import load_scp

BILABIALS = set(PHONE_CLASSES["bilabials"])
RATE = 100.0


def bilabial_minima(feats: dict, phones: dict, to_points) -> list[tuple[str, int, float, np.ndarray]]:
    """Each bilabial of the tracks ``feats`` (utterance, its phone index, the smallest aperture/width
    inside it, the AAM vector of that frame): the shipped filter's (vsynth.aam.closures)."""
    from vsynth.aam.closures import bilabial_minima as minima

    return minima(feats, phones, to_points, RATE)


def closure_target(feats: dict, phones: dict, to_points) -> tuple[np.ndarray, int, float]:
    """The mean closed AAM vector, how many training bilabials gave it, and their closed share."""
    minima = bilabial_minima(feats, phones, to_points)
    ratios, vectors = np.array([r for _, _, r, _ in minima]), np.array([v for *_, v in minima])
    closed = ratios < CLOSURE_RATIO
    return vectors[closed].mean(0), int(closed.sum()), float(closed.mean())


def blend(syn: dict, phones: dict, target: np.ndarray, weight: float, width: float) -> dict:
    out = {}
    for utt, m in syn.items():
        m = np.array(m, float)
        t = np.arange(len(m))
        for s in phones.get(utt, []):
            if s.symbol in BILABIALS:
                c = 0.5 * (s.start + s.end) * RATE
                g = np.exp(-0.5 * ((t - c) / max(width * (s.end - s.start) * RATE, 1.0)) ** 2)[:, None]
                m = m + weight * g * (target - m[min(int(c), len(m) - 1)])
        out[utt] = m
    return out


def score_cells(ref: dict, out: dict, phones: dict, reference: dict, model, pose, to_points) -> str:
    """The table's cells of a synthesis ``out``: correlation, RMSE with means removed, landmark
    error (px), the bilabials' aperture ratio and closed share against the ``reference``'s."""
    s = system_scores(ref, out, shape_model=(model, pose))
    a = articulation(out, phones, RATE, to_points)["bilabials"]
    return (f"{s['correlation']['mean']:.4f} | {s['rmse_centred']['mean']:.1f} | {s['landmark_px']['mean']:.3f} | "
            f"{a['ratio']:.3f} / {reference['ratio']:.3f} | {100 * a['closed_share']:.1f}% / "
            f"{100 * reference['closed_share']:.1f}% |")


def shape_model():
    """The recipe dir's AAM, the speaker background's pose, and AAM vectors -> their 34 landmarks."""
    model = AAM.load("exp/aam/model/aam.npz")
    _, info = load_background("exp/aam/model")
    pose = np.array(info["pose"])
    return model, pose, lambda c: landmarks(model, c, pose)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="exp/dnn_D_blstm_mge", help="a model dir with synth/<set>/feats.scp")
    parser.add_argument("--sets", nargs="+", default=["dev", "test"])
    parser.add_argument("--weights", nargs="+", type=float, default=[0.0, 0.3, 0.5, 0.7, 1.0])
    parser.add_argument("--widths", nargs="+", type=float, default=[0.3, 0.5])
    args = parser.parse_args()
    model, pose, to_points = shape_model()
    train = load_scp("data/train/feats.scp"), read_ctm("data/train/phones.ctm")
    target, count, share = closure_target(*train, to_points)
    print(f"target: the mean of {count} closed frames ({100 * share:.1f}% of the training bilabials close)")
    print("| set | weight | width | correlation | RMSE, means removed | landmarks (px) | bilabials: ratio / "
          "reference's | closed / reference's |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.sets:
        ref, phones = load_scp(f"data/{name}/feats.scp"), read_ctm(f"data/{name}/phones.ctm")
        syn = load_scp(f"{args.system}/synth/{name}/feats.scp")
        r = articulation(ref, phones, RATE, to_points)["bilabials"]
        for weight in args.weights:
            for width in args.widths if weight else args.widths[:1]:
                out = blend(syn, phones, target, weight, width)
                print(f"| {name} | {weight:g} | {width:g} | {score_cells(ref, out, phones, r, model, pose, to_points)}")


if __name__ == "__main__":
    main()

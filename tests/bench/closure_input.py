"""Study (not a test; docs/fidelity.md, issue 41): a closure input that lets the sequence model commit.
closure_gate.py blends a closure target in at the bilabials a classifier expects to close, and the
others stay at the network's average of closing and non-closing tokens. Here the shipped sequence
model (conf/dnn/blstm_mge.yaml, PH inputs) gets one more input per frame: 1 inside a bilabial that
closes, 0 elsewhere. In training the flag comes from the track (the lips close inside the phone:
smallest aperture/width under 5%), so the network learns both kinds of token apart; at synthesis it
comes from closure_gate's logistic regression on what a synthesis knows (a threshold chosen on
dev), or, as the *oracle* row, from the held-out set's own track. A network of the same seed with the
input always 0 is the paired baseline. Run in a finished recipe dir (two networks, about 5 min on
two cores):
  python tests/bench/closure_input.py [--out exp/studies/closure_input]
Prints the gate's figures, then per set and flag source the correlation, the RMSE with means
removed, the landmark error and the bilabials' aperture ratio and closed share against the
reference's."""

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closure_gate import closed_labels, fit_logistic, tokens  # noqa: E402
from closure_targets import RATE, bilabial_minima, score_cells, shape_model  # noqa: E402

from vsynth.aam.articulation import CLOSURE_RATIO, articulation  # noqa: E402
from vsynth.data.ctm import read_ctm  # noqa: E402
from vsynth.data.datadir import read_frame_rate  # noqa: E402
from vsynth.dnn.config import load_network_config  # noqa: E402
from vsynth.dnn.data import FrameSet, load_frames, load_stats  # noqa: E402
from vsynth.dnn.systems import dense_positions, num_dvs_of, system_groups  # noqa: E402
from vsynth.utils.kaldi_io import load_scp  # noqa: E402


def flag_frames(frames: FrameSet, phones: dict, chosen: set) -> np.ndarray:
    """(N,) 1.0 inside the bilabials ``chosen`` ((utterance, phone index) pairs), 0 elsewhere."""
    out = np.zeros(len(frames), np.float32)
    for k, utt in enumerate(frames.utts):
        s, e = frames.offsets[k], frames.offsets[k + 1]
        for i, p in enumerate(phones.get(utt, [])):
            if (utt, i) in chosen:
                a, b = int(round(p.start * RATE)), max(int(round(p.end * RATE)), int(round(p.start * RATE)) + 1)
                out[s + min(a, e - s):s + min(b, e - s)] = 1.0
    return out


def with_flag(frames: FrameSet, flag: np.ndarray) -> FrameSet:
    return dataclasses.replace(frames, dense=np.column_stack([frames.dense, flag]).astype(np.float32))


def tracked_closures(feats: dict, phones: dict, to_points) -> set:
    return {(utt, i) for utt, i, r, _ in bilabial_minima(feats, phones, to_points) if r < CLOSURE_RATIO}


def gated(phones: dict, toks: dict, prob, threshold: float) -> set:
    out = set()
    for utt, ts in toks.items():
        if ts:
            for (i, _), p in zip(ts, prob(np.array([f for _, f in ts]))):
                if p >= threshold:
                    out.add((utt, i))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="conf/dnn/blstm_mge.yaml")
    parser.add_argument("--features", default="D")
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.3, 0.4, 0.5])
    parser.add_argument("--out", default="exp/studies/closure_input")
    args = parser.parse_args()
    from vsynth.dnn.seqinfer import load_seq_trained
    from vsynth.dnn.seqtrain import train_seq
    from vsynth.dnn.synthesis import TrainedSystem, trajectories

    model, pose, to_points = shape_model()
    system = system_groups("conf/features", args.features)
    dv_model = "exp/dv/dv_model.npz"
    num_dvs = num_dvs_of(dv_model if Path(dv_model).is_file() else "none")
    stats = load_stats("dump/stats.npz")
    rate = read_frame_rate("dump/train")
    positions = np.append(dense_positions(system.groups, num_dvs, system.window(rate)), -1)
    data = {}
    for name in ("train", "dev", "test"):
        ph, wd = read_ctm(f"data/{name}/phones.ctm"), read_ctm(f"data/{name}/words.ctm")
        feats = load_scp(f"data/{name}/feats.scp")
        frames = load_frames(f"dump/{name}", system, num_dvs, stats, outputs=name != "test")
        data[name] = (feats, ph, tokens(ph, wd), frames)
    feats, ph, toks, train = data["train"]
    x, y = closed_labels(feats, ph, toks, to_points)
    prob = fit_logistic(x, y)
    closing = tracked_closures(feats, ph, to_points)
    print(f"train: {len(closing)} of {len(y)} bilabials close; flagged frames "
          f"{int(flag_frames(train, ph, closing).sum())} of {len(train)}")
    config = load_network_config(args.config)
    out = Path(args.out)
    nets = {}
    for kind in ("baseline", "flag"):
        flag = flag_frames(train, ph, closing) if kind == "flag" else np.zeros(len(train), np.float32)
        dev = data["dev"][3]
        dev_flag = flag_frames(dev, data["dev"][1], tracked_closures(data["dev"][0], data["dev"][1], to_points))
        d = out / kind
        if not (d / "history.json").is_file():
            # early stopping on dev with the dev track's own flags: what the network can learn from them
            train_seq(config, with_flag(train, flag), with_flag(dev, dev_flag if kind == "flag" else 0 * dev_flag),
                      positions, stats, rate, d, resume=True, log=lambda m, k=kind: print(f"{k}: {m}", flush=True))
        nets[kind] = load_seq_trained(d / "best.pt", rate, train.dim, len(positions), len(stats["outputs_mean"]))
    print("| set | network | closure input at synthesis | correlation | RMSE, means removed | landmarks (px) | "
          "bilabials: ratio / reference's | closed / reference's |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("dev", "test"):
        ref, phones, tk, frames = data[name]
        reference = articulation(ref, phones, RATE, to_points)["bilabials"]
        sources = [("baseline", "none", set())] + [("flag", f"gate {t:g}", gated(phones, tk, prob, t))
                                                  for t in args.thresholds]
        sources.append(("flag", "*oracle*: the track's closures", tracked_closures(ref, phones, to_points)))
        for kind, label, chosen in sources:
            ts = TrainedSystem(out / kind, {"input_dim": frames.dim}, system, stats, num_dvs, rate, nets[kind])
            syn = dict(trajectories(ts, with_flag(frames, flag_frames(frames, phones, chosen))))
            print(f"| {name} | {kind} | {label} ({len(chosen)} flagged) | "
                  f"{score_cells(ref, syn, phones, reference, model, pose, to_points)}", flush=True)


if __name__ == "__main__":
    main()

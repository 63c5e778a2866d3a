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
  python tests/bench/closure_input.py [--out exp/studies/closure_input] [--closed-frames]
      [--closure-weight W] [--aperture-weight A] [--no-flag [--no-column]]
--closed-frames marks only the frames where the track's lips are shut (training) and as many about
the phone's centre (synthesis); --closure-weight weighs the marked frames W times in the losses;
--aperture-weight adds A times the inner-lip aperture's squared error (a linear function of the
AAM vector, in units of its variance) to the losses; --no-flag trains the paired baseline alone.
Prints the training closures, then per set and flag source the correlation, the RMSE with means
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

from vsynth.aam.articulation import CLOSURE_RATIO, aperture_width, articulation  # noqa: E402
from vsynth.data.ctm import read_ctm  # noqa: E402
from vsynth.data.datadir import read_frame_rate  # noqa: E402
from vsynth.dnn.config import load_network_config  # noqa: E402
from vsynth.dnn.data import FrameSet, load_frames, load_stats  # noqa: E402
from vsynth.dnn.systems import dense_positions, num_dvs_of, system_groups  # noqa: E402
from vsynth.utils.kaldi_io import load_scp  # noqa: E402


def chosen_phones(frames: FrameSet, phones: dict, chosen: set):
    """(utterance, its first frame in ``frames``, its frame count, phone) of each bilabial ``chosen``
    ((utterance, phone index) pairs), in the frames' order."""
    for k, utt in enumerate(frames.utts):
        s, e = frames.offsets[k], frames.offsets[k + 1]
        for i, p in enumerate(phones.get(utt, [])):
            if (utt, i) in chosen:
                yield utt, s, e - s, p


def flag_frames(frames: FrameSet, phones: dict, chosen: set) -> np.ndarray:
    """(N,) 1.0 inside the bilabials ``chosen`` ((utterance, phone index) pairs), 0 elsewhere."""
    out = np.zeros(len(frames), np.float32)
    for _, s, n, p in chosen_phones(frames, phones, chosen):
        a, b = int(round(p.start * RATE)), max(int(round(p.end * RATE)), int(round(p.start * RATE)) + 1)
        out[s + min(a, n):s + min(b, n)] = 1.0
    return out


def closed_frames(frames: FrameSet, feats: dict, phones: dict, chosen: set, to_points) -> tuple[np.ndarray, float]:
    """(N,) 1.0 at the frames of the bilabials ``chosen`` where the track's lips are closed
    (aperture/width under CLOSURE_RATIO), and the mean length of those closures in frames."""
    out = np.zeros(len(frames), np.float32)
    runs = []
    for utt, s, n, p in chosen_phones(frames, phones, chosen):
        a = int(p.start * RATE)
        b = min(max(int(p.end * RATE), a + 1), n)
        ap, width = aperture_width(to_points(feats[utt][a:b]))
        shut = ap / width < CLOSURE_RATIO
        out[s + a:s + b] = shut
        runs.append(int(shut.sum()))
    return out, float(np.mean(runs)) if runs else 0.0


def centre_frames(frames: FrameSet, phones: dict, chosen: set, length: float) -> np.ndarray:
    """(N,) 1.0 over ``length`` frames about the centre of each bilabial ``chosen``: where a synthesis,
    which does not know when inside the phone the lips meet, puts the closure."""
    out = np.zeros(len(frames), np.float32)
    half = max(length / 2.0, 0.5)
    for _, s, n, p in chosen_phones(frames, phones, chosen):
        c = 0.5 * (p.start + p.end) * RATE
        a, b = int(round(c - half)), int(round(c + half))
        out[s + max(a, 0):s + min(max(b, a + 1), n)] = 1.0
    return out


NO_COLUMN = False  # --no-column: the baseline without the input column (the shipped network's inputs)


def with_flag(frames: FrameSet, flag: np.ndarray) -> FrameSet:
    if NO_COLUMN:
        return frames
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


def aperture_direction(stats: dict, to_points, feats: dict) -> tuple[np.ndarray, float]:
    """The inner-lip aperture as a linear function of the z-normalised static outputs (its gradient
    at the training tracks' mean frame, by finite differences: the AAM's shape, so the landmarks, are
    linear in the AAM vector), and its variance over the training frames in those units."""
    d = len(stats["outputs_mean"]) // 3
    mean, std = stats["outputs_mean"][:d], stats["outputs_std"][:d]
    c0 = np.vstack(list(feats.values())).mean(0)
    a0 = aperture_width(to_points(c0[None]))[0][0]
    g = np.array([(aperture_width(to_points((c0 + 1e-2 * np.eye(d)[k])[None]))[0][0] - a0) / 1e-2 for k in range(d)])
    gz = g * std
    z = (np.vstack(list(feats.values())) - mean) / std
    return gz, float((z @ gz).var())


def weigh_closures(weight: float, aperture: tuple[np.ndarray, float] | None = None,
                   aperture_weight: float = 0.0) -> None:
    """Make stage 8's sequence-model losses weigh the frames whose closure input is 1 (the last dense
    column) ``weight`` times the others, the frame MSE and the trajectory's error alike, and add
    ``aperture_weight`` times the squared error of the inner-lip aperture (``aperture``: its
    direction in the normalised statics and its variance) to each (a study's patch of
    vsynth.dnn.seqtrain, not the recipe's)."""
    import torch

    from vsynth.dnn import seqtrain
    from vsynth.dnn.mge import mlpg_torch

    pad, state = seqtrain.pad_batch, {}
    gz = torch.as_tensor(aperture[0], dtype=torch.float32) if aperture else None

    def pad_batch(data, index, with_targets=True):
        out = pad(data, index, with_targets)
        state["w"] = 1.0 + (weight - 1.0) * out[1][..., -1]
        return out

    def mouth(z, ref, w):
        """The aperture's weighted squared error over frames, in units of its variance."""
        if gz is None or not aperture_weight:
            return 0.0
        err = ((z[..., : len(gz)] - ref[..., : len(gz)]) @ gz.to(z.dtype)) ** 2
        return aperture_weight * (err * w).sum() / (w.sum() * aperture[1])

    def frame_loss(pred, targets, mask):
        w = mask * state["w"]
        return (((pred - targets) ** 2) * w[..., None]).sum() / (w.sum() * pred.shape[2]) + mouth(pred, targets, w)

    def generation_terms(pred, targets, lengths, mean, std):
        d = pred.shape[2] // 3
        mean_t, std_t = torch.as_tensor(mean, dtype=pred.dtype), torch.as_tensor(std, dtype=pred.dtype)
        var = np.asarray(std, np.float64) ** 2
        total, spread, norm, lips = pred.new_zeros(()), pred.new_zeros(()), 0.0, []
        for i, n in enumerate(lengths):
            z = (mlpg_torch(pred[i, :n] * std_t + mean_t, var) - mean_t[:d]) / std_t[:d]
            ref, w = targets[i, :n, :d], state["w"][i, :n]
            total = total + (((z - ref) ** 2) * w[:, None]).sum()
            norm += float(w.sum())
            lips.append((z, ref, w))
            if n > 1:
                ratio = torch.log(z.var(0, unbiased=False) + 1e-4) - torch.log(ref.var(0, unbiased=False) + 1e-4)
                spread = spread + (ratio**2).mean()
        extra = sum(mouth(z, ref, w) * float(w.sum()) for z, ref, w in lips) / norm if gz is not None else 0.0
        return total / (norm * d) + extra, spread / len(lengths)

    seqtrain.pad_batch, seqtrain.frame_loss, seqtrain.generation_terms = pad_batch, frame_loss, generation_terms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="conf/dnn/blstm_mge.yaml")
    parser.add_argument("--features", default="D")
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.3, 0.4, 0.5])
    parser.add_argument("--sets", nargs="+", default=["dev", "test"])
    parser.add_argument("--out", default="exp/studies/closure_input")
    parser.add_argument("--closed-frames", action="store_true",
                        help="the input marks the frames where the track's lips are shut (training), and as many "
                             "frames about the phone's centre (synthesis), not the whole phone")
    parser.add_argument("--closure-weight", type=float, default=1.0,
                        help="the losses weigh the frames of a closing bilabial this many times the others")
    parser.add_argument("--aperture-weight", type=float, default=0.0,
                        help="add this many times the inner-lip aperture's squared error (in units of its "
                             "variance) to the losses")
    parser.add_argument("--no-flag", action="store_true", help="train the paired baseline only (with the losses' "
                        "changes): what the loss does without the closure input")
    parser.add_argument("--no-column", action="store_true", help="with --no-flag: the baseline without the input "
                        "column, as the shipped network (its initial weights the shipped one's)")
    args = parser.parse_args()
    global NO_COLUMN
    NO_COLUMN = args.no_column and args.no_flag
    from vsynth.dnn.seqinfer import load_seq_trained
    from vsynth.dnn.seqtrain import train_seq
    from vsynth.dnn.synthesis import TrainedSystem, trajectories

    model, pose, to_points = shape_model()
    system = system_groups("conf/features", args.features)
    dv_model = "exp/dv/dv_model.npz"
    num_dvs = num_dvs_of(dv_model if Path(dv_model).is_file() else "none")
    stats = load_stats("dump/stats.npz")
    rate = read_frame_rate("dump/train")
    positions = dense_positions(system.groups, num_dvs, system.window(rate))
    if not NO_COLUMN:
        positions = np.append(positions, -1)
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
    if args.closure_weight != 1.0 or args.aperture_weight:
        weigh_closures(args.closure_weight, aperture_direction(stats, to_points, feats) if args.aperture_weight
                       else None, args.aperture_weight)
    config = load_network_config(args.config)
    out = Path(args.out)
    nets = {}
    loss_tag = ("" if args.closure_weight == 1.0 else f"_w{args.closure_weight:g}") + (
        f"_ap{args.aperture_weight:g}" if args.aperture_weight else "")
    flagged = ("flag_closed" if args.closed_frames else "flag") + loss_tag
    base = ("shipped" if NO_COLUMN else "baseline") + (f"_ap{args.aperture_weight:g}" if args.aperture_weight else "")
    length = 0.0
    if args.closed_frames:
        _, length = closed_frames(train, feats, ph, closing, to_points)
        print(f"train: the lips shut for {length:.1f} frames of a closing bilabial on average")

    def marks(frames, phones, chosen, track=None):
        if not args.closed_frames:
            return flag_frames(frames, phones, chosen)
        if track is not None:
            return closed_frames(frames, track, phones, chosen, to_points)[0]
        return centre_frames(frames, phones, chosen, length)

    for kind in (base,) if args.no_flag else (base, flagged):
        flag = marks(train, ph, closing, feats) if kind != base else np.zeros(len(train), np.float32)
        dev = data["dev"][3]
        dev_flag = marks(dev, data["dev"][1], tracked_closures(data["dev"][0], data["dev"][1], to_points),
                         data["dev"][0])
        d = out / kind
        if not (d / "history.json").is_file():
            # early stopping on dev with the dev track's own flags: what the network can learn from them
            train_seq(config, with_flag(train, flag), with_flag(dev, 0 * dev_flag if kind == base else dev_flag),
                      positions, stats, rate, d, resume=True, log=lambda m, k=kind: print(f"{k}: {m}", flush=True))
        nets[kind] = load_seq_trained(d / "best.pt", rate, train.dim, len(positions), len(stats["outputs_mean"]))
    print("| set | network | closure input at synthesis | correlation | RMSE, means removed | landmarks (px) | "
          "bilabials: ratio / reference's | closed / reference's |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.sets:
        ref, phones, tk, frames = data[name]
        reference = articulation(ref, phones, RATE, to_points)["bilabials"]
        sources = [(base, "none", set())]
        if not args.no_flag:
            sources += [(flagged, f"gate {t:g}", gated(phones, tk, prob, t)) for t in args.thresholds]
            sources.append((flagged, "*oracle*: the track's closures", tracked_closures(ref, phones, to_points)))
        for kind, label, chosen in sources:
            ts = TrainedSystem(out / kind, {"input_dim": frames.dim}, system, stats, num_dvs, rate, nets[kind])
            syn = dict(trajectories(ts, with_flag(frames, marks(frames, phones, chosen))))
            print(f"| {name} | {kind} | {label} ({len(chosen)} flagged) | "
                  f"{score_cells(ref, syn, phones, reference, model, pose, to_points)}", flush=True)


if __name__ == "__main__":
    main()

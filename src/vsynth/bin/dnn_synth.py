"""Stage 9: synthesis of a dumped set with a trained system (the seed's DNN frame by frame, a
sequence model of vsynth.dnn.seq utterance by utterance): forward pass, de-normalisation, MLPG
with the per-dimension variances of the training outputs (with --gv, MLPG considering the global
variance of the training trajectories, Toda & Tokuda 2007). Writes <out>/feats.{ark,scp} (static AAM
trajectories at the archives' frame rate).

Only the dump's inputs are read (its labels' frames); the output dimension and the normalisation
come from the trained system (<exp>/stats.npz, the statistics it was trained with), so a set with
no video and no AAM features synthesises the same as one with them."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.data.datadir import read_frame_rate, write_frame_rate
from vsynth.dnn.data import load_frames, load_stats
from vsynth.dnn.infer import load_trained
from vsynth.dnn.seqinfer import load_seq_trained
from vsynth.dnn.systems import dense_positions, num_dvs_of, system_groups
from vsynth.features.frames import uses_dvs
from vsynth.features.generalise import clip_warning
from vsynth.mlpg import mlpg, mlpg_gv
from vsynth.utils.kaldi_io import write_ark


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--features-dir", default="conf/features")
    parser.add_argument("--stats", help="normalisation statistics (default: <exp>/stats.npz, stage 8's copy)")
    parser.add_argument(
        "--require-dvs", action="store_true", help="fail unless the system has DV inputs (for predicted-DV synthesis)"
    )
    parser.add_argument(
        "--gv", action="store_true", help="MLPG with global variance (the GV statistics of the training set)"
    )
    parser.add_argument("--gv-weight", type=float, default=1.0, help="weight of the GV term (HTS's default 1)")
    parser.add_argument("exp_dir", help="trained system (best.pt, input.json)")
    parser.add_argument("dump_dir", help="a dump dir with <set>/{ids,numerics}.scp")
    parser.add_argument("set_name", help="e.g. test")
    parser.add_argument("dv_model")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    exp = Path(args.exp_dir)
    info = json.loads((exp / "input.json").read_text())
    system = system_groups(args.features_dir, info["features"])
    groups = system.groups
    if args.require_dvs and not uses_dvs(groups):
        print(
            f"dnn_synth: ERROR: {exp} (system {info['features']}) was trained without DV inputs; predicted DVs "
            "would not change its output. Use a system with DV features (DV, PHDV).",
            file=sys.stderr,
        )
        return 1
    stats_path = Path(args.stats) if args.stats else exp / "stats.npz"
    if not stats_path.is_file():
        print(f"dnn_synth: ERROR: {stats_path}: no normalisation statistics (stage 8 writes them)", file=sys.stderr)
        return 1
    num_dvs = num_dvs_of(args.dv_model)
    stats = load_stats(stats_path)
    if args.gv and "gv_mean" not in stats:
        print(
            f"dnn_synth: ERROR: {stats_path} holds no global-variance statistics (written by stage 7 since "
            "MLPG with GV exists); rerun stages 7 and 8, or synthesise without --gv",
            file=sys.stderr,
        )
        return 1
    data = load_frames(Path(args.dump_dir) / args.set_name, system, num_dvs, stats, outputs=False)
    if data.dim != info["input_dim"]:
        print(
            f"dnn_synth: ERROR: {exp} was trained on inputs of {info['input_dim']} dimensions, but "
            f"{args.dump_dir}/{args.set_name} gives {data.dim} for system {info['features']}",
            file=sys.stderr,
        )
        return 1
    for k, utt in enumerate(data.utts):  # once per sentence, with the share of its frames
        if utt in data.clipped:
            frames = int(data.offsets[k + 1] - data.offsets[k])
            warning = clip_warning("dnn_synth", utt, data.clipped[utt], frames, "frames", data.outside[utt])
            print(warning, file=sys.stderr)
    mean, std = stats["outputs_mean"], stats["outputs_std"]
    positions = dense_positions(groups, num_dvs, data.window)
    try:
        if info.get("model", "dnn") == "dnn":
            model = load_trained(exp / "best.pt", data.dim, positions, len(mean))
        else:  # a sequence model (vsynth.dnn.seq): the whole utterance at once
            rate = read_frame_rate(Path(args.dump_dir) / args.set_name)
            model = load_seq_trained(exp / "best.pt", rate, data.dim, len(positions), len(mean))
    except ValueError as e:
        print(f"dnn_synth: ERROR: {e}", file=sys.stderr)
        return 1
    items = []
    for k, utt in enumerate(data.utts):
        s, e = data.offsets[k], data.offsets[k + 1]
        pred = model(data.active[s:e], data.dense[s:e])
        if args.gv:
            traj = mlpg_gv(pred * std + mean, std**2, stats["gv_mean"], stats["gv_var"], args.gv_weight)
        else:
            traj = mlpg(pred * std + mean, std**2)
        items.append((utt, traj.astype(np.float32)))
    write_ark(Path(args.out_dir) / "feats", items)
    write_frame_rate(args.out_dir, read_frame_rate(Path(args.dump_dir) / args.set_name))
    how = f" (MLPG with GV, weight {args.gv_weight:g})" if args.gv else ""
    print(f"dnn_synth: synthesised {len(items)} utterances of {args.dump_dir}/{args.set_name} with {exp}{how}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

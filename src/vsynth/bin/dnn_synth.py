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

from vsynth.data.datadir import read_frame_rate, write_frame_rate
from vsynth.dnn.data import load_frames
from vsynth.dnn.synthesis import SynthesisError, check_gv, load_system, trajectories
from vsynth.dnn.systems import num_dvs_of, system_groups
from vsynth.features.frames import uses_dvs
from vsynth.features.generalise import clip_warning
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
    parser.add_argument("--closures", help="a closure filter (closures.npz, steps/train_dnn.sh) applied after MLPG")
    parser.add_argument("exp_dir", help="trained system (best.pt, input.json)")
    parser.add_argument("dump_dir", help="a dump dir with <set>/{ids,numerics}.scp")
    parser.add_argument("set_name", help="e.g. test")
    parser.add_argument("dv_model")
    parser.add_argument("out_dir")
    return parser


def commit_closures(path, items, dump: Path, rate: float):
    """The trajectories with the closure filter at ``path`` applied, each utterance's phones read off
    the dump's inputs (the network's)."""
    from vsynth.aam.closures import Closures, phones_from_compact
    from vsynth.utils.kaldi_io import load_scp

    closures = Closures.load(path)
    if not closures.enabled:
        print(f"dnn_synth: the closure filter {path} is off ({closures.summary.get('off')})", file=sys.stderr)
        return items
    ids, numerics = load_scp(dump / "ids.scp"), load_scp(dump / "numerics.scp")
    out = [(utt, closures.apply(traj, phones_from_compact(ids[utt], numerics[utt], rate), rate)) for utt, traj in items]
    print(f"dnn_synth: bilabial closures committed ({path})")
    return out


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    exp = Path(args.exp_dir)
    info = json.loads((exp / "input.json").read_text())
    system = system_groups(args.features_dir, info["features"])
    if args.require_dvs and not uses_dvs(system.groups):
        print(
            f"dnn_synth: ERROR: {exp} (system {info['features']}) was trained without DV inputs; predicted DVs "
            "would not change its output. Use a system with DV features (DV, PHDV).",
            file=sys.stderr,
        )
        return 1
    dump = Path(args.dump_dir) / args.set_name
    rate = read_frame_rate(dump)
    try:
        ts = load_system(exp, args.features_dir, num_dvs_of(args.dv_model), rate, args.stats)
        if args.gv:
            check_gv(ts)
        data = load_frames(dump, ts.system, ts.num_dvs, ts.stats, outputs=False)
        ts.check(data, str(dump))
    except SynthesisError as e:
        print(f"dnn_synth: ERROR: {e}", file=sys.stderr)
        return 1
    for k, utt in enumerate(data.utts):  # once per sentence, with the share of its frames
        if utt in data.clipped:
            frames = int(data.offsets[k + 1] - data.offsets[k])
            warning = clip_warning("dnn_synth", utt, data.clipped[utt], frames, "frames", data.outside[utt])
            print(warning, file=sys.stderr)
    items = trajectories(ts, data, args.gv, args.gv_weight)
    if args.closures:
        items = commit_closures(args.closures, items, dump, rate)
    write_ark(Path(args.out_dir) / "feats", items)
    write_frame_rate(args.out_dir, rate)
    how = f" (MLPG with GV, weight {args.gv_weight:g})" if args.gv else ""
    print(f"dnn_synth: synthesised {len(items)} utterances of {args.dump_dir}/{args.set_name} with {exp}{how}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

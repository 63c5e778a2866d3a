"""Stage 7: compact inputs (unit ids + numerics), outputs (AAM + deltas + delta-deltas) to ark/scp,
normalisation statistics from the training set, and the dense input dimension of every system.

  dump_features dump <label-dir> <data-dir|none> <dv-model.npz|none> <out-dir>
  dump_features stats <train-dump-dir> <stats.npz>
  dump_features dims <dv-model.npz|none> <out.json> <system.yaml>...
"""

import argparse
import json
from pathlib import Path

from vsynth.dnn.systems import num_dvs_of, read_system
from vsynth.features.dump import compute_stats, dump_set
from vsynth.features.frames import dimension
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump")
    d.add_argument("--tolerance", type=int, default=5, help="frames two streams of an utterance may differ by")
    d.add_argument("label_dir", help="stage 6's labels (labels.scp, dv_labels.scp)")
    d.add_argument("--frame-rate", type=float, required=True,
                   help="frame rate of the inputs (with a data dir, it must be the data dir's)")
    d.add_argument("data_dir", help="the data dir of the AAM features (feats.scp, frame_rate), or 'none': inputs only")
    d.add_argument("dv_model", help="dv_model.npz of stage 4, or 'none'")
    d.add_argument("out_dir")
    s = sub.add_parser("stats")
    s.add_argument("dump_dir")
    s.add_argument("stats")
    m = sub.add_parser("dims")
    m.add_argument("--frame-rate", type=float, required=True, help="frame rate of the dumps (their windows in frames)")
    m.add_argument("dv_model", help="dv_model.npz of stage 4, or 'none'")
    m.add_argument("out_json")
    m.add_argument("systems", nargs="+")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if args.command == "dump":
        names = []
        if args.dv_model != "none":
            from vsynth.dv.learn import dv_symbol, load_dv_model

            names = [dv_symbol(k) for k in range(len(load_dv_model(args.dv_model).centroids))]
        data = None if args.data_dir == "none" else args.data_dir
        counts = dump_set(args.label_dir, data, names, args.out_dir, args.tolerance, rate=args.frame_rate)
        print(f"dump_features: {args.label_dir}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    elif args.command == "stats":
        stats = compute_stats(args.dump_dir, args.stats)
        print(f"dump_features: statistics of {int(stats['outputs_frames'])} frames of {args.dump_dir} -> {args.stats}")
    else:
        num_dvs = num_dvs_of(args.dv_model)
        dims = {}
        for path in args.systems:
            system = read_system(path)
            window = system.window(args.frame_rate)
            dims[Path(path).stem] = {
                "groups": system.groups,
                "window_ms": system.window_ms,
                "window": window,
                "dimension": dimension(system.groups, num_dvs, window),
            }
        with atomic_write(args.out_json) as f:
            json.dump(dims, f, indent=2)
            f.write("\n")
        for name, d in dims.items():
            print(f"dump_features: system {name}: input dimension {d['dimension']}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""The table of syntheses (vsynth.systems): write it from the recipe's options, or print the columns
of its rows that a stage needs.

  systems write [options] <systems.tsv>
  systems select [--family F] [--timing T] [--dvs "a b"] [--names "a b"] [--done true]
                 [--columns c1,c2 | --scp] <systems.tsv>
"select" prints one line per row, the columns separated by tabs (a config's path may hold a space;
read a row with IFS=$'\t' read -r ...), in the table's order, or in the order of --names; --done
true keeps the rows whose synthesis is finished (<synth_dir>/.done)."""

import argparse
import sys
from pathlib import Path

from vsynth.systems import COLUMNS, read_systems, recipe_systems, write_systems
from vsynth.utils.cli import split_list


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="write the recipe's table")
    w.add_argument("--dnn-systems", required=True, help="feature systems of the DNNs, space-separated")
    w.add_argument("--features-dir", default="conf/features")
    w.add_argument("--dnn-conf", required=True)
    w.add_argument("--hsmm-conf", required=True)
    w.add_argument("--dominance-conf", required=True)
    w.add_argument("--asr-modes", default="", help="recognition modes of the audio-only rows, space-separated")
    w.add_argument("--seq-confs", default="",
                   help="sequence models' configs (conf/dnn/*.yaml), space-separated (quote a path with a space)")
    w.add_argument("--seq-systems", default="D", help="the feature systems each sequence model is trained on")
    w.add_argument("--acoustic-confs", default="",
                   help="acoustic models' configs (conf/acoustic/*.yaml), space-separated (quote a path with a space)")
    w.add_argument("--exp", default="exp")
    w.add_argument("table")
    s = sub.add_parser("select", help="print columns of the rows")
    s.add_argument("--family")
    s.add_argument("--timing")
    s.add_argument("--dvs", help="these DV conditions only, space-separated (e.g. \"- pred matched\": no oracle)")
    s.add_argument("--scp", action="store_true", help="print <name>=<synth_dir>/feats.scp instead of --columns")
    s.add_argument("--names", help="these systems only, in this order (space- or comma-separated); unknown names fail")
    s.add_argument("--skip-unknown", action="store_true", help="with --names: name the unknown ones and go on")
    s.add_argument("--done", choices=("true", "false"), default="false")
    s.add_argument("--columns", default="name", help=f"comma-separated, of: {','.join(COLUMNS)}")
    s.add_argument("table")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if args.command == "write":
        from vsynth.acoustic.model import acoustic_label, load_acoustic_config
        from vsynth.dnn.seqconfig import load_seq_config, model_tag
        from vsynth.dnn.systems import system_groups
        from vsynth.features.frames import uses_dvs

        dnn, seq_features, seq_confs = [], [], []
        try:
            for names, out in ((args.dnn_systems, dnn), (args.seq_systems, seq_features)):
                for name in names.split():
                    out.append((name, uses_dvs(system_groups(args.features_dir, name).groups)))
            for config in split_list(args.seq_confs, "--seq-confs"):
                seq_confs.append((config, model_tag(load_seq_config(config))))
            acoustic = [(c, acoustic_label(load_acoustic_config(c)))
                        for c in split_list(args.acoustic_confs, "--acoustic-confs")]
        except ValueError as e:
            print(f"systems: ERROR: {e}", file=sys.stderr)
            return 1
        modes = args.asr_modes.split()
        table = recipe_systems(dnn, args.dnn_conf, args.hsmm_conf, args.dominance_conf, modes, args.exp,
                               seq_confs, seq_features, acoustic)
        changed = write_systems(table, args.table)
        print(f"systems: {args.table}: {len(table)} systems" + ("" if changed else " (unchanged)"))
        return 0
    try:
        table = read_systems(args.table)
    except ValueError as e:
        print(f"systems: ERROR: {e}", file=sys.stderr)
        return 1
    columns = args.columns.split(",")
    bad = [c for c in columns if c not in COLUMNS]
    if bad:
        print(f"systems: ERROR: unknown column(s) {', '.join(bad)} (known: {', '.join(COLUMNS)})", file=sys.stderr)
        return 1
    if args.names is not None:
        by_name = {s.name: s for s in table}
        names = args.names.replace(",", " ").split()
        unknown = [n for n in names if n not in by_name]
        if unknown and not args.skip_unknown:
            print(f"systems: ERROR: {args.table} has no system {', '.join(unknown)}", file=sys.stderr)
            return 1
        if unknown:
            print(f"systems: {args.table} has no system {', '.join(unknown)}: left out", file=sys.stderr)
            names = [n for n in names if n in by_name]
        table = [by_name[n] for n in names]
    for s in table:
        if args.family and s.family != args.family or args.timing and s.timing != args.timing:
            continue
        if args.dvs is not None and s.dvs not in args.dvs.split():
            continue
        if args.done == "true" and not (Path(s.synth_dir) / ".done").is_file():
            continue
        print(f"{s.name}={s.synth_dir}/feats.scp" if args.scp else "\t".join(getattr(s, c) for c in columns))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

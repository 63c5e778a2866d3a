"""The table, plot and JSON of a study (local/study_*.sh): one network per system and setting,
scored on dev (where a choice is made) and on test (reported beside it, never used to choose).

  study_report window|rate|dvs|layers|data|seeds --frame-rate R <networks.list> <dev-scores-dir>
               <test-scores-dir> <out-dir>

networks.list is local/study_networks.sh's: one line per network, tab-separated, <system> <dump dir> <features dir>
<dv exp dir> <exp dir> <name> <setting> [<dnn config>] (the window in ms each side, the modelling
rate in fps, the number of DVs, the network's <layers>x<units>, the share of the training
utterances, or the training seed; a dump dir named dump holds
oracle DVs, dump_dvpred predicted ones); the scores
dirs hold steps/score.sh's <name>.json of each network. --frame-rate is the modelling rate of the
window study's dumps, or the rate the rate study scores at (the build's).
"""

import argparse
import sys
from pathlib import Path

from vsynth.scoring.studies import STUDIES, study_rows, write_report


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", choices=tuple(STUDIES))
    parser.add_argument("--frame-rate", type=float, required=True, help="the modelling rate of the dumps")
    parser.add_argument("networks")
    parser.add_argument("dev_scores")
    parser.add_argument("test_scores")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    # tab-separated fields (a path may hold a space); a line without a tab: space-separated
    networks = [line.split("\t") if "\t" in line else line.split()
                for line in Path(args.networks).read_text().splitlines() if line.strip()]
    bad = [" ".join(n) for n in networks if len(n) not in (7, 8)]
    if bad:
        print(f"study_report: ERROR: {args.networks}: expected 7 or 8 fields per line, got: {bad[0]}", file=sys.stderr)
        return 1
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = study_rows(args.study, networks, Path(args.dev_scores), Path(args.test_scores), args.frame_rate)
    write_report(args.study, rows, out, args.frame_rate)
    print(f"study_report: {len(rows)} networks -> {out}/RESULTS.md, {out}/{args.study}.png")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

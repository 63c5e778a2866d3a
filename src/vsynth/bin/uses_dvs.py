"""Print "true" if a feature system (conf/features/<system>.yaml) has inputs from the DVs, else
"false": the one rule (vsynth.features.frames.uses_dvs) the shell scripts ask."""

import argparse
import sys

from vsynth.dnn.systems import read_system
from vsynth.features.frames import uses_dvs


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("systems", nargs="+", help="feature system files")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    for path in args.systems:
        try:
            groups = read_system(path).groups
        except ValueError as e:
            print(f"uses_dvs: ERROR: {e}", file=sys.stderr)
            return 1
        print("true" if uses_dvs(groups) else "false")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

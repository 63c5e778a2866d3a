"""Split a data dir into N parts of contiguous utterances: <data>/split<N>/{1..N}."""

import argparse
import sys

from vsynth.data.datadir import split_data_dir


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", help="data directory, e.g. data/train")
    parser.add_argument("num_jobs", type=int, help="number of parts")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        split_data_dir(args.data, args.num_jobs)
    except ValueError as e:
        print(f"split_data: ERROR: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

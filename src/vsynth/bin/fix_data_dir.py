"""Keep only the utterances present in every file of a data dir, sort, and rebuild spk2utt."""

import argparse
import sys

from vsynth.data.datadir import fix_data_dir


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", help="data directory, e.g. data/train")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    kept, removed = fix_data_dir(args.data, log=lambda m: print(f"fix_data_dir: {m}"))
    print(f"fix_data_dir: kept {kept} utterances, removed {removed}; originals in {args.data}/.backup")
    if kept == 0:
        print(f"fix_data_dir: ERROR: no utterances left in {args.data}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

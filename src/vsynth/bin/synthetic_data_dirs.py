"""Write data/{train,dev,test} from a generated synthetic corpus (see vsynth.bin.synthetic_corpus)."""

import argparse
import sys

from vsynth.synthetic.corpus import write_data_dirs


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("corpus_dir")
    parser.add_argument("data_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        counts = write_data_dirs(args.corpus_dir, args.data_dir)
    except FileNotFoundError as e:
        print(f"synthetic_data_dirs: ERROR: {e}", file=sys.stderr)
        return 1
    print("synthetic_data_dirs: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Copy the utterances listed in a file from one data dir into another (every table and CTM)."""

import argparse

from vsynth.data.datadir import subset_data_dir


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--utt-list", required=True, help="file whose first field per line is an utterance id")
    parser.add_argument("src")
    parser.add_argument("dst")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    with open(args.utt_list, encoding="utf-8") as f:
        keep = {line.split(maxsplit=1)[0] for line in f if line.strip()}
    n = subset_data_dir(args.src, args.dst, keep)
    print(f"subset_data_dir: {n} utterances in {args.dst}")
    return 0 if n else 1


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Print the record of the corpus stage 0 prepared (JSON, for <data>/corpus.json), or with --line
the sentence every report opens with: corpus, speaker, root, video format and split protocol."""

import argparse
import json

from vsynth.corpus.info import corpus_info, describe


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--line", action="store_true", help="print the one-line description instead")
    parser.add_argument("corpus", help="grid, synthetic or generic")
    parser.add_argument("data_dir", help="the data dir of stage 0, e.g. data")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    info = corpus_info(args.corpus, args.data_dir)
    print(describe(info) if args.line else json.dumps(info, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

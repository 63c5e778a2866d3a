"""Scan a GRID corpus root: video.scp, text, utt2spk, spk2utt and words.ctm, plus split lists."""

import argparse
import sys

from vsynth.corpus.prepare import prepare_grid


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speaker", default="s1", help="speaker id, the prefix of every utterance id")
    parser.add_argument("--test-list", default="", help="file of test utterance ids, one per line")
    parser.add_argument(
        "--num-test", type=int, default=50, help="without a test list: this many test utterances, a seeded choice"
    )
    parser.add_argument("--dev-fraction", type=float, default=0.1, help="share of the non-test utterances for dev")
    parser.add_argument("--seed", type=int, default=0, help="seed of the dev selection")
    parser.add_argument("root", help="corpus root with video/ and align/")
    parser.add_argument("out_dir", help="output dir, e.g. data/local/grid")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    test_ids = None
    if args.test_list:
        with open(args.test_list, encoding="utf-8") as f:
            test_ids = [line.strip() for line in f if line.strip()]
    try:
        good, bad = prepare_grid(
            args.root, args.out_dir, args.speaker, test_ids, args.dev_fraction, args.seed, args.num_test
        )
    except FileNotFoundError as e:
        print(f"grid_prepare: ERROR: {e}", file=sys.stderr)
        return 1
    for utt, reason in bad:
        print(f"grid_prepare: WARNING: skipping {utt}: {reason}", file=sys.stderr)
    print(f"grid_prepare: {len(good)} utterances prepared, {len(bad)} skipped")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

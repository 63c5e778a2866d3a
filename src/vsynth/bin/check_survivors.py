"""Count the utterances that came through a stage; name the others; fail under a minimum share.

The reasons are read from '<utt> <reason>' files written by the jobs.
"""

import argparse
import sys


def _ids(path):
    with open(path, encoding="utf-8") as f:
        return [line.split(maxsplit=1)[0] for line in f if line.strip()]


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--min-fraction", type=float, default=0.95, help="fewest share of utterances accepted")
    parser.add_argument("--what", default="stage", help="name of the stage in messages")
    parser.add_argument("expected", help="file whose first field per line lists the utterances that went in")
    parser.add_argument("kept", help="file whose first field per line lists the utterances that came out")
    parser.add_argument("reasons", nargs="*", help="'<utt> <reason>' files")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    expected, kept = _ids(args.expected), set(_ids(args.kept))
    reasons = {}
    for path in args.reasons:
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.strip():
                    utt, _, reason = line.rstrip("\n").partition(" ")
                    reasons.setdefault(utt, reason)
    lost = [u for u in expected if u not in kept]
    for utt in lost:
        print(
            f"{args.what}: utterance {utt} did not come through: {reasons.get(utt, 'no reason recorded')}",
            file=sys.stderr,
        )
    share = (len(expected) - len(lost)) / len(expected) if expected else 0.0
    print(f"{args.what}: {len(expected) - len(lost)} of {len(expected)} utterances came through ({100 * share:.1f}%)")
    if share < args.min_fraction:
        print(
            f"{args.what}: ERROR: fewer than {100 * args.min_fraction:.0f}% of the utterances came through",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

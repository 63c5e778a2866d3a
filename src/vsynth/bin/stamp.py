"""Completion markers and their chain (see vsynth.utils.stamp):

  stamp check [--options S] <marker> <input>...   exit 0 when up to date; 1 (saying why) when the stage
                                                  must be redone; 3 (one line naming the stage to rerun)
                                                  when something it reads is unfinished or not current
  stamp write [--options S] [--per-utterance] [--output F]... <marker> <input>...
                                                  verify the outputs, write the marker, register it as
                                                  their producer
  stamp forget <file>...                          forget which stage wrote a file (one you made in its place)
"""

import argparse
import sys

from vsynth.utils.stamp import DIGESTS, REFUSE, UP_TO_DATE, check, forget, write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=["check", "write", "forget"])
    parser.add_argument("--options", default="", help="the stage's options, as one string")
    parser.add_argument("--output", action="append", default=[], help="an output to verify (repeatable)")
    parser.add_argument("--per-utterance", action="store_true",
                        help="write: its outputs are per utterance (lost input utterances are dropped, not redone)")
    parser.add_argument("--quiet", action="store_true", help="check: do not say why it redoes")
    parser.add_argument("--what", default="", help="check: the step's name, for the refusal")
    parser.add_argument("marker")
    parser.add_argument("inputs", nargs="*")
    return parser


def main(argv=None) -> int:
    import os
    import time

    t0 = time.perf_counter()
    args = get_parser().parse_args(argv)
    try:
        if args.action == "forget":
            for path in [args.marker, *args.inputs]:
                print(f"stamp: {path}: {'forgotten' if forget(path) else 'no stage is recorded as writing it'}")
            return 0
        if args.action == "check":
            status, reason = check(args.marker, args.inputs, args.options)
            if status == UP_TO_DATE:
                return 0
            if status == REFUSE:
                print(f"{args.what or args.marker}: ERROR: {reason}", file=sys.stderr)
                return REFUSE
            if not args.quiet and reason != "not done yet":
                print(f"{args.marker}: redoing: {reason}")
            return 1
        write(args.marker, args.inputs, args.output, args.options, per_utterance=args.per_utterance)
        return 0
    finally:
        DIGESTS.save()
        times = os.environ.get("VSYNTH_STAMP_TIMES")  # tests/bench/noop_rerun.sh: the cost of the checks
        if times:
            with open(times, "a", encoding="utf-8") as f:
                f.write(f"{args.action} {time.perf_counter() - t0:.4f} {args.marker}\n")


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Completion markers (see vsynth.utils.stamp):

  stamp check [--options S] <marker> <input>...   exit 0 when up to date, else print why and exit 1
  stamp write [--options S] [--output F]... <marker> <input>...   verify the outputs, write the marker
"""

import argparse

from vsynth.utils.stamp import check, write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=["check", "write"])
    parser.add_argument("--options", default="", help="the stage's options, as one string")
    parser.add_argument("--output", action="append", default=[], help="an output to verify (repeatable)")
    parser.add_argument("--quiet", action="store_true", help="check: do not say why")
    parser.add_argument("marker")
    parser.add_argument("inputs", nargs="*")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if args.action == "check":
        reason = check(args.marker, args.inputs, args.options)
        if reason is None:
            return 0
        if not args.quiet and reason != "not done yet":
            print(f"{args.marker}: redoing: {reason}")
        return 1
    write(args.marker, args.inputs, args.output, args.options)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

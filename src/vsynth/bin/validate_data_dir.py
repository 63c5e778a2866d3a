"""Check a data dir: sorting, duplicates, cross-file consistency, paths, frame rate, alignments."""

import argparse
import sys

from vsynth.data.datadir import validate_data_dir


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--check-files",
        default="true",
        choices=["true", "false"],
        help="check that the files named in scp tables exist",
    )
    parser.add_argument("--need-video", default="true", choices=["true", "false"], help="require video.scp")
    parser.add_argument("data", help="data directory, e.g. data/train")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    report = validate_data_dir(args.data, check_files=args.check_files == "true", need_video=args.need_video == "true")
    for w in report.warnings:
        print(f"validate_data_dir: WARNING: {w}", file=sys.stderr)
    if not report.ok:
        for e in report.errors:
            print(f"validate_data_dir: ERROR: {e}", file=sys.stderr)
        print(f"validate_data_dir: {args.data} failed validation ({len(report.errors)} problem(s))", file=sys.stderr)
        return 1
    print(f"validate_data_dir: successfully validated data directory {args.data}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Print the lines of a table whose first field is (or with --exclude, is not) listed in an id file."""

import argparse
import sys

from vsynth.data.datadir import filter_lines


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--exclude", action="store_true", help="keep the lines whose key is not listed")
    parser.add_argument("id_list", help="file whose first field per line is an id")
    parser.add_argument("table", nargs="?", default="-", help="input table (default: stdin)")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    with open(args.id_list, encoding="utf-8") as f:
        ids = [line.split(maxsplit=1)[0] for line in f if line.strip()]
    if args.table == "-":
        lines = sys.stdin.readlines()
    else:
        with open(args.table, encoding="utf-8") as f:
            lines = f.readlines()
    sys.stdout.writelines(filter_lines(ids, lines, exclude=args.exclude))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

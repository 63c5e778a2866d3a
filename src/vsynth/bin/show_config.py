"""Print a settings file with its ``base`` chain merged in, as sorted YAML (what a stage copies into
its exp dir and keys its caches on: comments and layout do not count), or with --files the files of
the chain (what a stage's up-to-date check depends on)."""

import argparse
import sys

import yaml

from vsynth.utils.config import read_settings, settings_files


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--files", action="store_true", help="list the files of the base chain instead")
    parser.add_argument("config")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        if args.files:
            print("\n".join(str(p) for p in settings_files(args.config)))
        else:
            yaml.safe_dump(read_settings(args.config), sys.stdout, sort_keys=True)
    except (OSError, ValueError, yaml.YAMLError) as e:
        print(f"show_config: ERROR: {args.config}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

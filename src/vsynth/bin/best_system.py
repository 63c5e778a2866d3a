"""Print the name of the system with the highest mean correlation among <dir>/<name>.json."""

import argparse
import json
import sys
from pathlib import Path


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results_dir")
    parser.add_argument("systems", nargs="+")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    scores = {}
    for s in args.systems:
        path = Path(args.results_dir) / f"{s}.json"
        if path.is_file():
            scores[s] = json.loads(path.read_text())["correlation"]["mean"]
    if not scores:
        print(f"best_system: ERROR: no scores in {args.results_dir} (run stage 12)", file=sys.stderr)
        return 1
    print(max(scores, key=scores.get))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

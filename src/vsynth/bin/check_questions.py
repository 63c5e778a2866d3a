"""Parse an HTS question file and report its questions (the 57 acoustic classes C-*, identities)."""

import argparse
import sys

from vsynth.labels.classes import ACOUSTIC_CLASSES
from vsynth.labels.questions import QuestionFileError, parse_questions


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("hed")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        questions = parse_questions(args.hed)
    except QuestionFileError as e:
        print(f"check_questions: ERROR: {e}", file=sys.stderr)
        return 1
    classes = [q for q in questions if q.name[2:] in ACOUSTIC_CLASSES and q.name.startswith("C-")]
    print(
        f"check_questions: {args.hed}: {len(questions)} questions, {len(classes)} acoustic classes of the current phone"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

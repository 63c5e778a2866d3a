"""Keep only the utterances present in every file of a data dir, sort, and rebuild spk2utt.

--recorded-by <stage>: a recipe stage drops them (stage 3, the utterances it cannot track): each
removed utterance is listed, with the stage, in the data dir's ``.dropped``, so that the earlier
stages that read the data dir take the loss as the recipe's own (vsynth.utils.stamp); a person's
call leaves no record, and the stages whose output depends on the set are redone."""

import argparse
import sys
from pathlib import Path

from vsynth.data.datadir import ctm_names, fix_data_dir, read_ctm, utt_table_names
from vsynth.utils.fileio import c_sorted, read_table
from vsynth.utils.stamp import DROPPED


def _all_utts(data: Path) -> set[str]:
    keys: set[str] = set()
    for name in utt_table_names(data):
        keys |= {k for k, _ in read_table(data / name, allow_empty_value=True)}
    for name in ctm_names(data):
        keys |= set(read_ctm(data / name))
    return keys


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--recorded-by", default="", help="the recipe stage that drops the utterances")
    parser.add_argument("data", help="data directory, e.g. data/train")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    before = _all_utts(Path(args.data)) if args.recorded_by else set()
    kept, removed = fix_data_dir(args.data, log=lambda m: print(f"fix_data_dir: {m}"))
    if args.recorded_by:
        gone = c_sorted(before - {k for k, _ in read_table(Path(args.data) / "utt2spk")})
        if gone:
            with open(Path(args.data) / DROPPED, "a", encoding="utf-8") as f:
                f.writelines(f"{u} {args.recorded_by}\n" for u in gone)
    print(f"fix_data_dir: kept {kept} utterances, removed {removed}; originals in {args.data}/.backup")
    if kept == 0:
        print(f"fix_data_dir: ERROR: no utterances left in {args.data}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

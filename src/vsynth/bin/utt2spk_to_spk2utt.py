"""Read utt2spk (a file or stdin) and print spk2utt, both in C order."""

import argparse
import sys

from vsynth.data.datadir import utt2spk_to_spk2utt


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("utt2spk", nargs="?", default="-", help="utt2spk file (default: stdin)")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    stream = sys.stdin if args.utt2spk == "-" else open(args.utt2spk, encoding="utf-8")
    utt2spk = {}
    for lineno, line in enumerate(stream, 1):
        fields = line.split()
        if len(fields) != 2:
            print(f"utt2spk_to_spk2utt: ERROR: {args.utt2spk}:{lineno}: expected '<utt> <spk>'", file=sys.stderr)
            return 1
        utt2spk[fields[0]] = fields[1]
    rows = sorted(utt2spk_to_spk2utt(utt2spk), key=lambda kv: kv[0].encode())
    for spk, utts in rows:
        print(f"{spk} {utts}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

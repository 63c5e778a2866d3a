"""Compare two word CTMs (reference, hypothesis): mean absolute boundary difference and share within
a tolerance. Prints the figures and writes them as JSON."""

import argparse
import json

from vsynth.align.sphinx import boundary_agreement
from vsynth.data.ctm import read_ctm
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tolerance-ms", type=float, default=40.0)
    parser.add_argument("ref_ctm")
    parser.add_argument("hyp_ctm")
    parser.add_argument("json_out")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    stats = boundary_agreement(read_ctm(args.ref_ctm), read_ctm(args.hyp_ctm), args.tolerance_ms / 1000)
    with atomic_write(args.json_out) as f:
        json.dump(stats, f, indent=2, sort_keys=True)
        f.write("\n")
    print(
        f"word boundaries vs {args.ref_ctm}: {stats['utterances']} utterances, {stats['boundaries']} boundaries, "
        f"mean |diff| = {stats['mean_abs_diff_ms']:.1f} ms, "
        f"{100 * stats['within_tolerance']:.1f}% within {args.tolerance_ms:.0f} ms"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

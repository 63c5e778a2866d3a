"""Warp synthesised AAM streams onto the reference time axis (src/vsynth/duration/warp.py):
piecewise linear through the phone boundaries of the synthesis' own (predicted) phone timings and
the reference's aligned ones. For scoring text-only synthesis frame by frame; the reference's
frame count comes from its feats.scp, and its features are not read."""

import argparse
import sys
from pathlib import Path

from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import stream_rate, write_frame_rate
from vsynth.duration.warp import warp
from vsynth.utils.kaldi_io import iter_scp, write_ark  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--rate", type=float, help="frame rate of both streams (default: the reference's, its feats.scp's frame_rate)"
    )
    parser.add_argument(
        "--anchors",
        choices=("phones", "ends"),
        default="phones",
        help="warp through every matched phone boundary, or stretch end to end",
    )
    parser.add_argument("hyp_phones_ctm", help="the synthesis' phone timings (predicted)")
    parser.add_argument("ref_phones_ctm", help="the reference's phone timings (forced alignment)")
    parser.add_argument("ref_feats_scp", help="the reference streams (only their lengths are used)")
    parser.add_argument("feats_scp", help="the synthesised streams")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    rate = stream_rate(args.ref_feats_scp) if args.rate is None else args.rate
    if args.rate is None and stream_rate(args.feats_scp) != rate:
        print(f"warp_feats: ERROR: {args.feats_scp} is at {stream_rate(args.feats_scp):g} fps, "
              f"the reference {args.ref_feats_scp} at {rate:g}", file=sys.stderr)
        return 1
    hyp, ref = read_ctm(args.hyp_phones_ctm), read_ctm(args.ref_phones_ctm)
    lengths = {u: m.shape[0] for u, m in iter_scp(args.ref_feats_scp)}
    items, missing = [], []
    for utt, feats in iter_scp(args.feats_scp):
        if utt not in hyp or utt not in ref or utt not in lengths:
            missing.append(utt)
            continue
        items.append((utt, warp(feats, hyp[utt], ref[utt], lengths[utt], rate, args.anchors == "phones")))
    for utt in missing:
        print(f"warp_feats: WARNING: {utt}: no reference or no timings; not warped", file=sys.stderr)
    write_ark(Path(args.out_dir) / "feats", items)
    write_frame_rate(args.out_dir, rate)
    print(f"warp_feats: {len(items)} utterances warped onto the reference time axis -> {args.out_dir}")
    return 1 if missing and not items else 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

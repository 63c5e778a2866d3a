"""Resample AAM streams to another frame rate (cubic spline through the frame centres, as stage 3
resamples the video-rate tracks): to score systems modelled at different rates against one
reference, frame for frame.

  resample_feats [--rate R] [--like <ref feats.scp>] <feats.scp> <out-dir>

The input's rate is the frame_rate beside its scp. With --like, each utterance gets exactly the
reference's number of frames, at the reference's rate (unless --rate is given); else round(T * R /
rate) frames. Writes <out-dir>/feats.{ark,scp} and <out-dir>/frame_rate.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from vsynth.aam.track import downsample
from vsynth.data.datadir import stream_rate, write_frame_rate
from vsynth.utils.kaldi_io import iter_scp, write_ark


def resample(values: np.ndarray, rate: float, target: float, num_frames: int) -> np.ndarray:
    """``num_frames`` frames at ``target`` fps of a stream at ``rate`` (the ends held beyond it)."""
    if len(values) == 1:
        return np.repeat(values, num_frames, axis=0)
    return downsample(values, rate, target, num_frames)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rate", type=float, help="the target rate (default: the reference's, with --like)")
    parser.add_argument("--like", help="a reference feats.scp: its frame counts (and its rate)")
    parser.add_argument("feats_scp")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if args.rate is None and args.like is None:
        print("resample_feats: ERROR: give --rate, --like or both", file=sys.stderr)
        return 1
    rate = stream_rate(args.feats_scp)
    target = args.rate if args.rate is not None else stream_rate(args.like)
    lengths = {u: len(m) for u, m in iter_scp(args.like)} if args.like else None
    items, missing = [], []
    for utt, m in iter_scp(args.feats_scp):
        if lengths is not None and utt not in lengths:
            missing.append(utt)
            continue
        n = lengths[utt] if lengths is not None else max(1, int(round(len(m) * target / rate)))
        items.append((utt, resample(m, rate, target, n).astype(np.float32)))
    for utt in missing:
        print(f"resample_feats: WARNING: {utt}: not in {args.like}; left out", file=sys.stderr)
    write_ark(Path(args.out_dir) / "feats", items)
    write_frame_rate(args.out_dir, target)
    print(f"resample_feats: {len(items)} utterances of {args.feats_scp}, {rate:g} -> {target:g} fps: {args.out_dir}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""DV-decode: AAM trajectories made of DV centroids alone, with no DNN and no phones. Each DV
segment of a DV CTM gets its DV's mean trajectory (stage 4's centroid, resampled to the segment's
length). With the oracle DVs of a test set (read off its own video) this measures how much of the
reference the oracle label itself carries; with predicted DVs it is the simplest no-video synthesis.
Writes <out>/feats.{ark,scp} at --frame-rate."""

import argparse
import sys
from pathlib import Path

import numpy as np

from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import stream_rate, write_frame_rate
from vsynth.dv.cluster import resample
from vsynth.dv.learn import dv_symbol, load_dv_model
from vsynth.utils.kaldi_io import write_ark


def decode_ctm(segments, model, dim: int, rate: float) -> np.ndarray:
    index = {dv_symbol(k): k for k in range(len(model.centroids))}
    num_frames = int(round(segments[-1].end * rate))
    out = np.zeros((num_frames, dim), np.float32)
    for seg in segments:
        s, e = int(round(seg.start * rate)), min(int(round(seg.end * rate)), num_frames)
        if e <= s:
            continue
        traj = model.centroid_trajectory(index[seg.symbol])
        out[s:e, : traj.shape[1]] = resample(traj, e - s)[:, :dim]
    return out


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frame-rate", type=float, help="default: the DV model's (the frame_rate beside it)")
    parser.add_argument("--dim", type=int, required=True, help="dimension of the AAM vector")
    parser.add_argument("dv_model", help="stage 4's dv_model.npz")
    parser.add_argument("dv_ctm")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    model = load_dv_model(args.dv_model)
    rate = stream_rate(args.dv_model) if args.frame_rate is None else args.frame_rate
    ctm = read_ctm(args.dv_ctm)
    try:
        items = [(utt, decode_ctm(segs, model, args.dim, rate)) for utt, segs in sorted(ctm.items())]
    except KeyError as e:
        print(f"dv_decode: ERROR: {args.dv_ctm}: unknown DV {e} (not one of {args.dv_model})", file=sys.stderr)
        return 1
    write_ark(Path(args.out_dir) / "feats", items)
    write_frame_rate(args.out_dir, rate)
    print(f"dv_decode: {len(items)} utterances of {args.dv_ctm} -> {args.out_dir}/feats.scp")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

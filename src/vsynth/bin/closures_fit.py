"""Fit the bilabial closure filter (src/vsynth/aam/closures.py) on a training set: its track
(<data>/feats.scp, the AAM vectors at <data>/frame_rate), its phone timings (<data>/phones.ctm) and
the AAM that maps the vectors to landmarks (<aam-dir>/aam.npz and the background's pose). Writes
<out> (npz) and prints what training showed: how many bilabials close, and how many the gate picks."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.aam.background import load_background
from vsynth.aam.closures import fit, load_settings
from vsynth.aam.model import AAM
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import read_frame_rate
from vsynth.scoring.score import landmarks
from vsynth.utils.kaldi_io import load_scp


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", default="conf/closures.yaml")
    parser.add_argument("data_dir", help="the training set: feats.scp, phones.ctm, frame_rate")
    parser.add_argument("aam_dir", help="the AAM model dir (aam.npz, the background's pose)")
    parser.add_argument("out", help="the filter (.npz)")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    settings = load_settings(args.config)
    data = Path(args.data_dir)
    for f in (data / "feats.scp", data / "phones.ctm"):
        if not f.is_file():
            print(f"closures_fit: ERROR: {f} is missing (the training track and its phone timings)", file=sys.stderr)
            return 1
    model = AAM.load(Path(args.aam_dir) / "aam.npz")
    _, info = load_background(args.aam_dir)
    pose = np.array(info["pose"])
    tracks = load_scp(data / "feats.scp")
    phones = read_ctm(data / "phones.ctm")
    missing = sorted(set(tracks) - set(phones))
    if missing:
        print(f"closures_fit: {len(missing)} utterance(s) of {data}/feats.scp have no phones in phones.ctm and are "
              f"left out (first: {missing[0]})", file=sys.stderr)
    tracks = {u: m for u, m in tracks.items() if u in phones}
    closures = fit(tracks, phones, lambda c: landmarks(model, c, pose), read_frame_rate(data), settings)
    closures.save(args.out)
    s = closures.summary
    if not closures.enabled:
        print(f"closures_fit: the filter is off: {s['off']}")
    else:
        print(f"closures_fit: {s['closed']} of {s['bilabials']} training bilabials close; the gate picks "
              f"{s['gated']} at {settings.threshold:g}, {s['gated_closed']} of which close (precision "
              f"{s['precision']:.2f}, recall {s['recall']:.2f}); wrote {args.out}")
    print("closures_fit: " + json.dumps(s, sort_keys=True))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

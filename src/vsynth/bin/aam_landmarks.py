"""The 34 landmarks (conf/landmarks.txt order) of synthesised AAM streams, decoded from their shape
part at the speaker background's pose (the frame the renderer paints into): a Kaldi archive of
(frames, 68) matrices, x0 y0 x1 y1 ... in that image's pixels."""

import argparse
from pathlib import Path

import numpy as np

from vsynth.aam.background import load_background
from vsynth.aam.model import AAM
from vsynth.scoring.score import landmarks
from vsynth.utils.kaldi_io import iter_scp, write_ark  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("model_dir", help="the AAM model dir (aam.npz, background.json)")
    parser.add_argument("feats_scp")
    parser.add_argument("out_stem", help="writes <out_stem>.ark and <out_stem>.scp")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    model = AAM.load(Path(args.model_dir) / "aam.npz")
    _, info = load_background(args.model_dir)
    pose = np.array(info["pose"])
    items = [
        (u, landmarks(model, m, pose).reshape(len(m), -1).astype(np.float32))
        for u, m in iter_scp(args.feats_scp)
    ]
    write_ark(args.out_stem, items)
    print(f"aam_landmarks: {len(items)} utterances -> {args.out_stem}.scp")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Stage 2's landmark review (vsynth.aam.review).

  aam_review.py overrides [--overrides <dir>] <video.scp> <landmark-dir>
      put the <utt>_<frame>.pts overrides (68 iBUG or 34 points) of training utterances into the
      landmarks dir in place of what they replace; restore what an override no longer replaces
  aam_review.py review --config <aam.yaml> <video.scp> <landmark-dir> <model-dir> <out-dir>
      <out>/landmarks.png (a contact sheet of the annotated frames), <out>/disagreements.{txt,png,json}
      (frames where the AAM fitted from dlib's points ends far from them) and <out>/pts/"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from vsynth.aam import review  # noqa: E402
from vsynth.aam.config import load_aam_config  # noqa: E402
from vsynth.landmarks import PtsError  # noqa: E402
from vsynth.utils.fileio import read_dict  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    o = sub.add_parser("overrides", help="apply the landmark overrides")
    o.add_argument("--overrides", default="", help="dir of <utt>_<frame>.pts files (empty: none)")
    o.add_argument("video_scp")
    o.add_argument("landmark_dir")
    r = sub.add_parser("review", help="contact sheet and disagreement list")
    r.add_argument("--config", required=True, help="AAM settings (the fitter's iterations and tolerance)")
    r.add_argument("--threshold", type=float, default=0.05, help="disagreement listed above this share of the IOD")
    r.add_argument("--extra-videos", type=int, default=20, help="unannotated training videos also checked")
    r.add_argument("--extra-step", type=int, default=25, help="every n-th frame of those")
    r.add_argument("video_scp")
    r.add_argument("landmark_dir")
    r.add_argument("model_dir")
    r.add_argument("out_dir")
    return parser

def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    videos = read_dict(args.video_scp)
    if args.command == "overrides":
        try:
            counts = review.apply_overrides(args.overrides or None, args.landmark_dir, set(videos))
        except (FileNotFoundError, PtsError) as e:
            print(f"aam_review: ERROR: {e}", file=sys.stderr)
            return 1
        print("aam_review: overrides: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        if counts["ignored"]:
            print(f"aam_review: {counts['ignored']} overrides name utterances that are not in training; ignored")
        return 0
    from vsynth.aam.fit import Fitter
    from vsynth.aam.model import AAM

    config = load_aam_config(args.config)
    model = AAM.load(Path(args.model_dir) / "aam.npz")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = review.contact_sheet(videos, args.landmark_dir, out / "landmarks.png")
    summary = review.disagreements(
        model,
        Fitter(model, config.max_iterations, config.tolerance),
        videos,
        args.landmark_dir,
        out,
        args.threshold,
        args.extra_videos,
        args.extra_step,
        config.seed,
    )
    print(
        f"aam_review: {n} annotated frames in {out}/landmarks.png; {summary['flagged']} of {summary['frames']} "
        f"frames checked disagree by over {100 * args.threshold:g}% of the IOD ({out}/disagreements.txt)"
    )
    return 0

if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

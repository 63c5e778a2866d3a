"""Stage 2: the speaker's head motion and blinks, learnt from dlib's points on the training videos
(src/vsynth/aam/face_motion.py), for the renderer to lay over the videos it makes: <out.json> and the
speaker's shut eyes mapped onto the background, <out>_shut_eyes.png.

  face_motion [--max-videos N] [--seed S] <video.scp> <aam-model-dir> <out.json>"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import random  # noqa: E402
import sys  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--max-videos", type=int, default=100, help="training videos read (a seeded subset)")
    parser.add_argument("--nj", type=int, default=1, help="processes reading the videos")
    parser.add_argument("--seed", type=int, default=0, help="seed of the subset and of every video's motion")
    parser.add_argument("video_scp")
    parser.add_argument("model_dir", help="the AAM model dir (its background.png: where the eyes are)")
    parser.add_argument("out_json")
    return parser


def main(argv=None) -> int:
    from vsynth.aam.background import load_background
    from vsynth.aam.detect import landmarks68
    from vsynth.aam.face_motion import FaceMotionError, learn, shut_eyes_path
    from vsynth.media import write_png
    from vsynth.utils.fileio import read_dict

    args = get_parser().parse_args(argv)
    videos = read_dict(args.video_scp)
    background, _ = load_background(args.model_dir)
    points = landmarks68(background)
    if points is None:
        print(f"face_motion: ERROR: no face on the speaker background {args.model_dir}/background.png", file=sys.stderr)
        return 1
    utts = sorted(videos)
    subset = sorted(random.Random(args.seed).sample(utts, min(args.max_videos, len(utts))))
    paths = [videos[u] for u in subset]
    try:
        print(f"face_motion: reading {len(paths)} training videos ({args.nj} processes)", file=sys.stderr)
        model, shut = learn(paths, background, points, args.seed, log=sys.stderr, nj=args.nj)
    except FaceMotionError as e:
        print(f"face_motion: ERROR: {e}", file=sys.stderr)
        return 1
    if shut is not None:
        write_png(shut_eyes_path(args.out_json), shut)
    model.save(args.out_json)
    median = sorted(model.blink_frames)[len(model.blink_frames) // 2] if model.blink_frames else 0
    outline = f"{len(model.person)} points" if model.person else "not found (the whole frame moves)"
    print(f"face_motion: {model.videos} videos, {model.seconds:.0f} s: {60 * model.blink_rate:.1f} blinks a minute "
          f"({len(model.blink_frames)} seen, median {median} frames); head within-video std: scale "
          f"{100 * model.within_std[0]:.2f}%, angle {model.within_std[1]:.4f} rad, shift {model.within_std[2]:.2f} / "
          f"{model.within_std[3]:.2f} px; the speaker's outline: {outline} -> {args.out_json}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Render AAM feature streams to video without the utterances' videos: each utterance of a feats
scp is painted by the AAM renderer over the speaker background stored with the model (stage 2's
background.png, at its pose), as H.264 mp4 at the background's video frame rate, with the audio of
--wav-scp muxed where given. Every system goes through the same renderer and background, so two
systems can be compared on screen. --video-scp (optional, for analysis only) puts the real video
on the left, captioned, where the utterance has one. --face-motion gives the rendered face the
speaker's own head motion and blinks (src/vsynth/aam/face_motion.py; each video's drawn from a
generator seeded by its utterance id).

Features at --feats-rate (the frame_rate beside the scp; 100 fps before streams carried one) are
brought to the video frame rate by the inverse of the tracking's upsampling (cubic spline at the
video frames' centres)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vsynth.aam.background import background_renderer, load_background, render_stream  # noqa: E402
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.render import caption, write_video  # noqa: E402
from vsynth.data.datadir import stream_rate  # noqa: E402
from vsynth.media import MediaError, read_audio_native, read_video  # noqa: E402
from vsynth.utils.fileio import read_dict  # noqa: E402
from vsynth.utils.kaldi_io import load_scp  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--feats-rate", type=float, help="frame rate of the feature stream (default: the frame_rate beside its scp)"
    )
    parser.add_argument("--wav-scp", help="audio to mux")
    parser.add_argument("--video-scp", help="real videos to show on the left (analysis only)")
    parser.add_argument("--caption", default="synthesis", help="caption of the rendered half (side by side)")
    parser.add_argument("--face-motion", help="the speaker's head motion and blinks (stage 2's face_motion.json)")
    parser.add_argument("model_dir", help="the AAM model dir: aam.npz, background.png, background.json")
    parser.add_argument("feats_scp")
    parser.add_argument("out_dir")
    return parser

def main(argv=None) -> int:
    import cv2

    cv2.setNumThreads(1)
    args = get_parser().parse_args(argv)
    try:
        model = AAM.load(Path(args.model_dir) / "aam.npz")
        background, info = load_background(args.model_dir)
    except (OSError, ValueError) as e:
        print(f"render_video: ERROR: {e}", file=sys.stderr)
        return 1
    renderer = background_renderer(model, background, info)
    motion = moving = None
    if args.face_motion:
        from vsynth.aam.face_motion import FaceMotionError, apply, blinks, load_model, person_mask

        try:
            motion, shut = load_model(args.face_motion)
        except FaceMotionError as e:
            print(f"render_video: ERROR: {e}", file=sys.stderr)
            return 1
        moving = person_mask(motion, background.shape[:2])  # the motion's weights over every frame
    videos = read_dict(args.video_scp) if args.video_scp else {}
    wavs = read_dict(args.wav_scp) if args.wav_scp else {}
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    feats = load_scp(args.feats_scp, dim=model.dim)  # the model's dimension; finite values
    if args.feats_rate is None:
        args.feats_rate = stream_rate(args.feats_scp)
    for utt in tqdm(sorted(feats.keys()), desc="render", mininterval=5):
        mat = feats[utt]
        rendered = render_stream(renderer, mat, background, info, args.feats_rate)
        moves = None
        if motion is not None and utt in videos:  # side by side: the rendered half moves alone
            rendered = apply(motion, rendered, utt, shut)
        elif motion is not None:  # the head's motion moves the encoder's planes, as the API's render does
            rendered, moves = blinks(motion, rendered, utt, shut)
        if utt in videos:
            try:
                real = read_video(videos[utt])
            except MediaError as e:
                print(f"render_video: ERROR: utterance {utt}: {e}", file=sys.stderr)
                return 1
            real = [real[min(k, len(real) - 1)] for k in range(len(rendered))]
            rendered = [np.hstack([caption(f, "reference"), caption(r, args.caption)]) for f, r in zip(real, rendered)]
        audio, sample_rate = None, 16000
        if utt in wavs:
            try:
                audio, sample_rate = read_audio_native(wavs[utt])
            except MediaError as e:
                print(f"render_video: ERROR: utterance {utt}: {e}", file=sys.stderr)
                return 1
        write_video(out / f"{utt}.mp4", rendered, info["frame_rate"], audio, sample_rate, warps=moves, warp_mask=moving)
    print(f"render_video: wrote {len(feats)} videos to {out}")
    return 0

if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

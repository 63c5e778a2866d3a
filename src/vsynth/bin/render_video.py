"""Render AAM feature streams to video: each utterance of a feats scp is painted into the frames of
its own video (the reference frames of the speaker) at the tracked pose, as H.264 mp4 with the audio
of wav.scp muxed where given; --side-by-side puts the real video on the left, with captions.

Features at --feats-rate (100 fps) are brought to the video's frame rate by the inverse of the
tracking's upsampling (cubic spline at the video frames' centres)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.render import Renderer, caption, write_video  # noqa: E402
from vsynth.aam.track import downsample  # noqa: E402
from vsynth.media import MediaError, read_video, read_wav, video_frame_rate  # noqa: E402
from vsynth.utils.fileio import read_dict  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--feats-rate", type=float, default=100.0, help="frame rate of the feature stream")
    parser.add_argument("--pose-scp", help="tracked poses (a, b, tx, ty) at the feature rate; else the mean pose")
    parser.add_argument("--wav-scp", help="audio to mux")
    parser.add_argument("--side-by-side", default="false", choices=["true", "false"])
    parser.add_argument("--caption", default="synthesis", help="caption of the rendered half")
    parser.add_argument("model", help="aam.npz")
    parser.add_argument("feats_scp")
    parser.add_argument("video_scp", help="the videos whose frames are painted into")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    import cv2
    import kaldiio

    cv2.setNumThreads(1)
    args = get_parser().parse_args(argv)
    model = AAM.load(args.model)
    renderer = Renderer(model)
    videos = read_dict(args.video_scp)
    wavs = read_dict(args.wav_scp) if args.wav_scp else {}
    poses = dict(kaldiio.load_scp(args.pose_scp)) if args.pose_scp else {}
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    failed = 0
    feats = kaldiio.load_scp(args.feats_scp)
    for utt in tqdm(sorted(feats.keys()), desc="render", mininterval=5):
        mat = np.asarray(feats[utt])
        if mat.shape[1] != model.dim:
            print(
                f"render_video: ERROR: {args.feats_scp}: utterance {utt} has {mat.shape[1]} dimensions, the model "
                f"{args.model} has {model.dim}",
                file=sys.stderr,
            )
            return 1
        try:
            frames = read_video(videos[utt])
        except (KeyError, MediaError) as e:
            print(f"render_video: WARNING: skipping {utt}: no reference video ({e})", file=sys.stderr)
            failed += 1
            continue
        rate = video_frame_rate(videos[utt])
        c = downsample(mat, args.feats_rate, rate, len(frames))
        pose = (
            downsample(np.asarray(poses[utt]), args.feats_rate, rate, len(frames))
            if utt in poses
            else np.repeat(model.mean_pose[None], len(frames), 0)
        )
        rendered = [renderer.paint(c[k], pose[k], frames[k]) for k in range(len(frames))]
        if args.side_by_side == "true":
            rendered = [
                np.hstack([caption(f, "reference"), caption(r, args.caption)]) for f, r in zip(frames, rendered)
            ]
        audio = read_wav(wavs[utt])[0] if utt in wavs else None
        write_video(out / f"{utt}.mp4", rendered, rate, audio)
    print(f"render_video: wrote {len(feats) - failed} videos to {out}")
    return 0 if failed < len(feats) else 1


if __name__ == "__main__":
    sys.exit(main())

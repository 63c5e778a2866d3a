"""Report on a tracked set: tracking accuracy against dlib and the AAM reconstruction ceiling.

Writes <out>/{accuracy.json,reconstruction.json,RESULTS.md,strip.png}, with --phones-ctm also
<out>/articulation.json (the mouth's opening and closure at phone centres, tracked against dlib), and,
for the first
utterance, <out>/<utt>_side_by_side.mp4 (real | AAM reconstruction, with the audio)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from vsynth.aam.articulation import table_lines  # noqa: E402
from vsynth.aam.evaluate import (  # noqa: E402
    load_track,
    reconstruction,
    tracked_articulation,
    tracking_accuracy,
    write_strip,
)
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.render import Renderer, caption, write_video  # noqa: E402
from vsynth.corpus.info import header_lines  # noqa: E402
from vsynth.data.ctm import read_ctm  # noqa: E402
from vsynth.media import read_video, read_wav, video_frame_rate  # noqa: E402
from vsynth.utils.fileio import atomic_write, read_dict  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--every", type=int, default=5, help="compare every n-th frame with dlib")
    parser.add_argument("--phones-ctm", help="phone timings of the set, for the articulation at phone centres")
    parser.add_argument("model")
    parser.add_argument("data_dir")
    parser.add_argument("track_dir")
    parser.add_argument("out_dir")
    return parser

def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = AAM.load(args.model)
    videos = read_dict(Path(args.data_dir) / "video.scp")
    acc = tracking_accuracy(videos, args.track_dir, args.every)
    rec, examples = reconstruction(model, videos, args.track_dir)
    outputs = [("accuracy", acc), ("reconstruction", rec)]
    art = None
    if args.phones_ctm:
        art = tracked_articulation(videos, args.track_dir, read_ctm(args.phones_ctm))
        outputs.append(("articulation", art))
    for name, figures in outputs:
        with atomic_write(out / f"{name}.json") as f:
            json.dump(figures, f, indent=2, sort_keys=True)
            f.write("\n")
    write_strip(examples, out / "strip.png")
    utt = sorted(videos)[0]
    frames = read_video(videos[utt])
    track = load_track(args.track_dir, utt)
    renderer = Renderer(model)
    both = [
        np.hstack(
            [
                caption(f, "real"),
                caption(renderer.paint(track["features"][k], track["pose"][k], f), "AAM reconstruction"),
            ]
        )
        for k, f in enumerate(frames)
    ]
    wavs = Path(args.data_dir) / "wav.scp"
    audio = read_wav(read_dict(wavs)[utt])[0] if wavs.is_file() else None
    write_video(out / f"{utt}_side_by_side.mp4", both, video_frame_rate(videos[utt]), audio)
    table = [
        f"# AAM on {args.data_dir} ({len(videos)} utterances)",
        "",
        *header_lines(),
        "| tracking vs dlib (share of inter-ocular distance) | value |",
        "|---|---|",
        f"| frames compared | {acc['frames']} |",
        f"| mean point-to-point error | {100 * acc['mean_error_iod']:.2f}% |",
        f"| median / 95th percentile | {100 * acc['median_error_iod']:.2f}% / {100 * acc['p95_error_iod']:.2f}% |",
        f"| outer lip / inner lip / jaw / nostrils | {100 * acc['outer_lip']:.2f}% / {100 * acc['inner_lip']:.2f}% / "
        f"{100 * acc['jaw']:.2f}% / {100 * acc['nostrils']:.2f}% |",
        f"| re-initialisations / lost frames | {acc['reinits']} / {acc['lost_frames']} |",
        "",
        "| reconstruction ceiling, mouth region | mean (std) |",
        "|---|---|",
        f"| PSNR | {rec['psnr_db']:.2f} dB ({rec['psnr_db_std']:.2f}) |",
        f"| SSIM | {rec['ssim']:.4f} ({rec['ssim_std']:.4f}) |",
        f"| CIEDE2000 | {rec['ciede2000']:.2f} ({rec['ciede2000_std']:.2f}) |",
        f"| frames | {rec['frames']} |",
        "",
    ]
    if art is not None:
        table += [
            "Articulation at phone centres (video frames), the tracked points against dlib's on the same frames:",
            "",
            *table_lines({"tracked (the reference)": art["tracked"], "dlib": art["dlib"]}),
            "",
        ]
    with atomic_write(out / "RESULTS.md") as f:
        f.write("\n".join(table))
    print("\n".join(table))
    return 0

if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Check every video of a video.scp decodes, and extract its audio to 16 kHz mono wav.

Writes ``<wav-dir>/<utt>.wav`` (atomically; existing files are kept, so a killed job resumes), a
wav.scp of the utterances that came through, and a list of the others with the reason.
"""

import argparse
import os
import sys

from tqdm import tqdm

from vsynth.media import MediaError, probe_video, read_audio, write_wav
from vsynth.utils.fileio import atomic_write, read_table


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sample-rate", type=int, default=16000)
    parser.add_argument("--wav-dir", required=True, help="where the wav files go")
    parser.add_argument("--min-frames", type=int, default=2, help="fewest decodable video frames accepted")
    parser.add_argument(
        "--no-audio", action="store_true", help="the corpus has no audio: check the videos only (an empty wav.scp)"
    )
    parser.add_argument("video_scp")
    parser.add_argument("wav_scp_out")
    parser.add_argument("bad_out", help="file listing '<utt> <reason>' for each utterance skipped")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    wav_dir = os.path.abspath(args.wav_dir)
    os.makedirs(wav_dir, exist_ok=True)
    good, bad = [], []
    for utt, video in tqdm(read_table(args.video_scp), desc="extract_audio", mininterval=5):
        wav = os.path.join(wav_dir, f"{utt}.wav")
        try:
            if args.no_audio:
                info = probe_video(video)
                if info.num_frames < args.min_frames:
                    raise MediaError(f"{video}: only {info.num_frames} video frames decode")
                continue
            if not os.path.isfile(wav):
                info = probe_video(video)
                if info.stream_frames and info.num_frames < info.stream_frames - 1:
                    raise MediaError(f"{video}: truncated: decoded {info.num_frames} of {info.stream_frames} frames")
                if info.num_frames < args.min_frames:
                    raise MediaError(f"{video}: only {info.num_frames} video frames decode")
                if not info.has_audio:
                    raise MediaError(f"{video}: no audio stream")
                write_wav(wav, read_audio(video, args.sample_rate), args.sample_rate)
            good.append((utt, wav))
        except MediaError as e:
            print(f"extract_audio: WARNING: skipping {utt}: {e}", file=sys.stderr)
            bad.append((utt, str(e)))
    with atomic_write(args.wav_scp_out) as f:
        f.writelines(f"{u} {w}\n" for u, w in good)
    with atomic_write(args.bad_out) as f:
        f.writelines(f"{u} {r}\n" for u, r in bad)
    if args.no_audio:
        print(f"extract_audio: {len(bad)} videos do not decode (no audio extracted)")
    else:
        print(f"extract_audio: {len(good)} extracted, {len(bad)} skipped")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

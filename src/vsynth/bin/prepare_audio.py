"""Check and convert recordings for lip sync: each audio file (any format FFmpeg reads, any sample
rate and channel count) is decoded, downmixed and resampled to 16 kHz mono 16-bit wav.

Input: a list of "<id> <path>" lines. Writes <wav-dir>/<id>.wav (atomically; a wav newer than its
source is kept, so a rerun does nothing), a wav.scp of the recordings that came through, and
'<id> <reason>' lines for the others: not audio, truncated, no speech (silence or a steady noise
only), longer than --max-duration. Each reason names the file.
"""

import argparse
import os
import sys
import wave

from vsynth.align.recognise import SAMPLE_RATE, speech_frames
from vsynth.media import MediaError, read_audio, write_wav
from vsynth.utils.fileio import atomic_write, read_table


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--wav-dir", required=True, help="where the 16 kHz wav files go")
    parser.add_argument("--max-duration", type=float, default=3600.0, help="longest recording accepted, s")
    parser.add_argument("audio_list")
    parser.add_argument("wav_scp_out")
    parser.add_argument("bad_out")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    os.makedirs(args.wav_dir, exist_ok=True)
    good, bad = [], []
    for utt, path in read_table(args.audio_list):
        wav = os.path.abspath(os.path.join(args.wav_dir, f"{utt}.wav"))
        try:
            if not os.path.isfile(path):
                raise MediaError(f"{path}: file does not exist")
            cached = os.path.isfile(wav) and os.path.getmtime(wav) >= os.path.getmtime(path)
            if cached:  # converted before: only the length is checked again (--max-duration may differ)
                with wave.open(wav, "rb") as w:
                    seconds = w.getnframes() / w.getframerate()
            else:
                samples = read_audio(path, SAMPLE_RATE)
                seconds = len(samples) / SAMPLE_RATE
            if seconds > args.max_duration:
                raise MediaError(
                    f"{path}: {seconds:.0f} s of audio is longer than the {args.max_duration:.0f} s accepted "
                    "(--max-duration)"
                )
            if not cached:
                if speech_frames(samples).sum() < 10:
                    raise MediaError(f"{path}: no speech found ({seconds:.1f} s of silence or steady noise only)")
                write_wav(wav, samples, SAMPLE_RATE)
                print(f"prepare_audio: {utt}: {path} -> {wav} ({seconds:.1f} s)")
            good.append(f"{utt} {wav}\n")
        except MediaError as e:
            print(f"prepare_audio: ERROR: {utt}: {e}", file=sys.stderr)
            bad.append(f"{utt} {e}\n")
    with atomic_write(args.wav_scp_out) as f:
        f.writelines(good)
    with atomic_write(args.bad_out) as f:
        f.writelines(bad)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

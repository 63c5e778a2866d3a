"""local/lipsync.sh --mode acoustic: each recording animated from its sound alone by an acoustic
model (vsynth.api's Synthesizer.from_sound over the recipe's models in place: no transcript, no
recognition, no phones), rendered over the speaker background with the recording muxed. Writes
into <out>: <utt>.mp4, aam.{ark,scp}, landmarks.{ark,scp}, frame_rate; prints 'lipsync: ...'
lines. A recording that cannot be animated (silent, too long, not audio) stops it before
anything is written, naming the recording."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--recipe-dir", default=".")
    p.add_argument("--face-motion", default="", help="face_motion.json ('' for a still head)")
    p.add_argument("--nj", type=int, default=1, help="rendering processes")
    p.add_argument("--model", default=None, help="the acoustic model (exp/acoustic_<name>; default: chosen on dev)")
    p.add_argument("system_dir", help="a synthesis network of the recipe (exp/dnn_<system>), whose models it loads")
    p.add_argument("wav_scp", help="the recordings at 16 kHz")
    p.add_argument("audio_scp", help="the recordings as given (muxed into the mp4s)")
    p.add_argument("out_dir")
    return p


def main(argv=None) -> int:
    import cv2

    cv2.setNumThreads(1)
    args = get_parser().parse_args(argv)
    from vsynth.api import InputError, Synthesizer
    from vsynth.package import PackageError
    from vsynth.utils.fileio import read_dict
    from vsynth.utils.kaldi_io import write_ark

    try:
        synth = Synthesizer.from_recipe(args.recipe_dir, args.system_dir, face_motion=args.face_motion or None)
        model = synth.acoustic(args.model)
    except (PackageError, InputError, ValueError, OSError) as e:
        print(f"lipsync_sound: ERROR: {e}", file=sys.stderr)
        return 1
    wavs, audio = read_dict(args.wav_scp), read_dict(args.audio_scp)
    anims = []
    for utt in sorted(wavs):
        try:
            anim = synth.from_sound(wavs[utt], utt, model.name)
        except InputError as e:
            print(f"lipsync_sound: ERROR: {utt}: {e}", file=sys.stderr)
            return 1
        for w in anim.warnings:
            print(f"lipsync: WARNING: {w}", file=sys.stderr)
        anims.append(anim)
        print(f"lipsync: {utt}: {anim.duration:.2f} s from its sound (acoustic model {model.name})", flush=True)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_ark(out / "aam", [(a.utt, a.aam) for a in anims])
    (out / "frame_rate").write_text(f"{synth.rate:g}\n")
    from vsynth.bin import aam_landmarks

    aam_landmarks.main([str(synth.package.file("aam/aam.npz").parent), str(out / "aam.scp"), str(out / "landmarks")])
    from vsynth.bin.animate_synth import render_all

    render_all([(a, out / f"{a.utt}.mp4", audio.get(a.utt, wavs[a.utt])) for a in anims], args.nj)
    print(f"lipsync_sound: {len(anims)} recording(s) -> {out}/<utt>.mp4 (acoustic model {model.name})")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""local/animate.sh's synthesis, in one process through the API (vsynth.api over the recipe's models
in place): every sentence of a timed data dir (text, phones.ctm, and lexicon.txt where the front end
wrote one) with its word CTM -> labels, DVs predicted from them, inputs, the network and MLPG, then
the renders over the speaker background (with its head motion and blinks, and the audio of
audio.scp or wav.scp muxed where the data dir has it). Writes into <out>: <utt>.mp4, aam.{ark,scp}
(the trajectories at the modelling rate), landmarks.{ark,scp}, <utt>.png (a contact sheet of its
phones); prints 'animate: [k/n] ...' progress lines and one 'dnn_synth: WARNING: <utt>: ...' line a
sentence whose inputs were clipped to the training range. Any sentence that cannot be animated
stops it before anything is written, naming the sentence."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--recipe-dir", default=".")
    parser.add_argument("--face-motion", default="", help="face_motion.json ('' for a still head)")
    parser.add_argument("--nj", type=int, default=1, help="rendering processes")
    parser.add_argument("--step", type=int, default=1, help="the number of its first progress line")
    parser.add_argument("--num-steps", type=int, default=2, help="the progress lines' total")
    parser.add_argument("--text", help="the sentences as typed, for the contact sheets' titles")
    parser.add_argument("model_dir", help="the network, exp/dnn_<system>")
    parser.add_argument("data_dir", help="text, phones.ctm [, lexicon.txt, audio.scp or wav.scp]")
    parser.add_argument("words_ctm")
    parser.add_argument("out_dir")
    return parser


_ANIMS: list = []


def _render(k: int) -> None:
    anim, path, audio = _ANIMS[k]
    anim.render(path, audio=audio)


def render_all(jobs: list, nj: int) -> None:
    """Render (animation, mp4 path, audio or None) jobs, ``nj`` processes at once (forked: the
    models loaded once are shared)."""
    _ANIMS[:] = jobs
    if nj > 1 and len(jobs) > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(min(nj, len(jobs))) as pool:
            pool.map(_render, range(len(jobs)))
    else:
        for k in range(len(jobs)):
            _render(k)


def main(argv=None) -> int:
    import cv2

    cv2.setNumThreads(1)
    args = get_parser().parse_args(argv)
    from vsynth.api import InputError, Synthesizer
    from vsynth.data.ctm import read_ctm
    from vsynth.package import PackageError
    from vsynth.text.frontend import read_lexicon
    from vsynth.utils.fileio import read_dict
    from vsynth.utils.kaldi_io import write_ark

    data, out = Path(args.data_dir), Path(args.out_dir)
    step = args.step

    def progress(what: str) -> None:
        nonlocal step
        print(f"animate: [{step}/{args.num_steps}] {what}", flush=True)
        step += 1

    try:
        synth = Synthesizer.from_recipe(args.recipe_dir, args.model_dir, face_motion=args.face_motion or None)
    except (PackageError, ValueError, OSError) as e:
        print(f"animate_synth: ERROR: {e}", file=sys.stderr)
        return 1
    what = "labels, DVs predicted from the phones, network, MLPG" if synth.uses_dvs else "labels, network, MLPG"
    progress(what)
    text = read_dict(data / "text")
    phones, words = read_ctm(data / "phones.ctm"), read_ctm(args.words_ctm)
    lexicon = read_lexicon(data / "lexicon.txt") if (data / "lexicon.txt").is_file() else None
    audio = next((read_dict(data / f) for f in ("audio.scp", "wav.scp") if (data / f).is_file()), {})
    anims = []
    for utt in sorted(text):
        try:
            if utt not in phones or utt not in words:
                raise InputError(f"sentence {utt}: no phone or word timings in {data / 'phones.ctm'}, {args.words_ctm}")
            anims.append(synth.from_phones(phones[utt], words[utt], text[utt].split(), utt, lexicon))
        except (InputError, ValueError) as e:
            print(f"animate_synth: ERROR: {e}", file=sys.stderr)
            return 1
    for a in anims:
        for w in a.warnings:  # the format of stage 9's tool, which animate.sh's summary reads
            model, _, rest = w.partition(": ")
            tool = {"AAM network": "dnn_synth", "duration model": "duration"}.get(model, model)
            print(f"{tool}: WARNING: {a.utt}: {rest}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    write_ark(out / "aam", [(a.utt, a.aam) for a in anims])
    (out / "frame_rate").write_text(f"{synth.rate:g}\n")
    from vsynth.bin import aam_landmarks, sentence_sheet

    aam_dir = str(synth.package.file("aam/aam.npz").parent)
    aam_landmarks.main([aam_dir, str(out / "aam.scp"), str(out / "landmarks")])
    sheet = ["--text", args.text] if args.text else []
    sentence_sheet.main([*sheet, aam_dir, str(out / "aam.scp"), str(data / "phones.ctm"), args.words_ctm, str(out)])
    progress("rendering")
    render_all([(a, out / f"{a.utt}.mp4", audio.get(a.utt)) for a in anims], args.nj)
    print(f"animate_synth: {len(anims)} sentence(s) -> {out}/<utt>.mp4 (system {synth.system})")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

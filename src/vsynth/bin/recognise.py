"""Recognise the phones of each recording of a wav.scp with pocketsphinx, with no transcript.

The audio may be in any format FFmpeg reads, at any sample rate (resampled to 16 kHz mono). Writes
the recognised words as a Kaldi text file (the phone loop's pseudo-words where it was used), a
phone CTM (41-symbol set, 10 ms), a word CTM, <out>/recognition.tsv (per recording: the path the
phones came from, whether and why the phone-loop fallback took over, the mean word posterior, the
number of pieces, the duration) and '<utt> <reason>' lines for the recordings that failed (no
speech, not audio, truncated, too long): the stage counts them against its 95% rule.
"""

import argparse
import math
import sys
import time
from pathlib import Path

from tqdm import tqdm

from vsynth.align.recognise import MODES, RecogniseError, Recogniser, cut_at_pauses
from vsynth.data.ctm import format_ctm_lines
from vsynth.media import MediaError, read_audio
from vsynth.utils.fileio import atomic_write, read_table


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mode", choices=MODES, default="lm", help="lm | grammar | allphone")
    parser.add_argument("--grammar", help="JSGF grammar of the grammar mode (e.g. local/grid/grid.jsgf)")
    parser.add_argument("--words", help="word list (one or more a line) of the grammar mode: a word loop")
    parser.add_argument("--fallback", choices=("true", "false"), default="true", help="phone loop where words fail")
    parser.add_argument("--min-confidence", type=float, default=0.0, help="lm mode: fall back under this posterior")
    parser.add_argument("--lw", type=float, help="language weight (default: pocketsphinx's)")
    parser.add_argument("--max-piece", type=float, default=20.0, help="longest piece decoded at once, s")
    parser.add_argument("--max-duration", type=float, default=3600.0, help="longest recording accepted, s")
    parser.add_argument("--lexicon", help="pronunciations of words neither dictionary has (word phones...)")
    parser.add_argument("wav_scp")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    extra = None
    if args.lexicon:
        from vsynth.text.frontend import read_lexicon

        extra = read_lexicon(args.lexicon)
    words = None
    if args.words:
        words = Path(args.words).read_text(encoding="utf-8").split()
        if not words:
            print(f"recognise: ERROR: the word list {args.words} is empty", file=sys.stderr)
            return 1
    try:
        rec = Recogniser(args.mode, args.grammar, words, args.fallback == "true", args.min_confidence, args.lw, extra)
    except (RecogniseError, OSError) as e:
        print(f"recognise: ERROR: {e}", file=sys.stderr)
        return 1
    start = time.perf_counter()
    table = read_table(args.wav_scp)
    text, phone_lines, word_lines, info, bad = [], [], [], [], []
    audio = {}
    for utt, path in table:  # decode first: the pieces' count sizes the progress bar
        try:
            samples = read_audio(path)
            seconds = len(samples) / 16000
            if seconds > args.max_duration:
                raise RecogniseError(
                    f"{path}: {seconds:.0f} s is longer than the {args.max_duration:.0f} s accepted (--max-duration)"
                )
            audio[utt] = samples
        except (MediaError, RecogniseError) as e:
            print(f"recognise: WARNING: skipping {utt}: {e}", file=sys.stderr)
            bad.append(f"{utt} {e}\n")
    pieces = {utt: cut_at_pauses(s, args.max_piece) for utt, s in audio.items()}  # cut once: bar size, then decoding
    num_pieces = sum(len(p) for p in pieces.values())
    with tqdm(total=num_pieces, desc=f"recognise ({args.mode})", unit="piece", mininterval=5) as bar:
        for utt, path in table:
            if utt not in audio:
                continue
            samples = audio.pop(utt)

            def progress(k, n, a, b, utt=utt):
                bar.update()
                if n > 1:
                    print(f"recognise: {utt}: piece {k} of {n} ({a:.1f}-{b:.1f} s)", file=sys.stderr, flush=True)

            try:
                r = rec.recognise(utt, samples, args.max_piece, progress=progress, pieces=pieces[utt])
            except (RecogniseError, MediaError) as e:
                msg = str(e) if str(e).startswith(path) else f"{path}: {e}"
                print(f"recognise: WARNING: skipping {utt}: {msg}", file=sys.stderr)
                bad.append(f"{utt} {msg}\n")
                continue
            if r.fallback:
                print(f"recognise: {utt}: phone-loop fallback ({r.reason})", file=sys.stderr)
            text.append(f"{utt} {' '.join(r.text)}\n")
            phone_lines += format_ctm_lines(utt, r.phones)
            word_lines += format_ctm_lines(utt, r.words)
            conf = "nan" if math.isnan(r.confidence) else f"{r.confidence:.3f}"
            info.append(
                f"{utt}\t{r.path}\t{str(r.fallback).lower()}\t{conf}\t{len(r.pieces)}\t{len(samples) / 16000:.2f}\t"
                f"{r.reason or '-'}\n"
            )
    for name, lines in (("text", text), ("phones.ctm", phone_lines), ("words.ctm", word_lines), ("bad", bad)):
        with atomic_write(out / name) as f:
            f.writelines(lines)
    with atomic_write(out / "recognition.tsv") as f:
        f.write("utt\tpath\tfallback\tconfidence\tpieces\tseconds\treason\n")
        f.writelines(info)
    seconds = sum(float(ln.split("\t")[5]) for ln in info)
    elapsed = time.perf_counter() - start
    with atomic_write(out / "timing") as f:  # for the real-time factor: wall seconds, audio seconds
        f.write(f"{elapsed:.2f} {seconds:.2f}\n")
    fell = sum(1 for ln in info if ln.split("\t")[2] == "true")
    print(
        f"recognise: {len(text)} of {len(table)} recordings recognised ({args.mode}; {fell} by the phone-loop fallback)"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""eSpeak NG speaks each sentence of a text-only data dir (the text front end's: text, lexicon.txt,
untimed/phones.ctm with its phrase breaks) for local/animate.sh --speak espeak: <speech-dir>/<utt>.wav
(16-bit, 22,050 Hz: <data-dir>/audio.scp, muxed into the videos) and <utt>.16k.wav (<data-dir>/wav.scp,
for stage 1's aligner); with --timing events also the phones as eSpeak timed them,
<data-dir>/phones.ctm and <align-dir>/{phones,words}.ctm (with --timing align, stage 1 aligns the
audio instead). eSpeak reads the front end's normalised words, a comma at each minor break and a full
stop at each major one (a pause of at least --pause-major s in untimed/phones.ctm). A sentence that
cannot be spoken stops it, named, before anything is written."""

import argparse
import sys
from pathlib import Path

from vsynth.data.ctm import as_written, format_ctm_lines, read_ctm
from vsynth.media import resample_int16
from vsynth.speak import SpeakError, Voice, speak, write_wav
from vsynth.text.frontend import read_lexicon
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--voice", default="en-us")
    parser.add_argument("--rate", type=int, default=175, help="words a minute")
    parser.add_argument("--pitch", type=int, default=50)
    parser.add_argument("--timing", choices=("events", "align"), default="events")
    parser.add_argument("--pause-major", type=float, default=0.3, help="the front end's pause at a major break, s")
    parser.add_argument("data_dir")
    parser.add_argument("speech_dir")
    parser.add_argument("align_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    d = Path(args.data_dir)
    voice = Voice(args.voice, args.rate, args.pitch)
    lexicon = read_lexicon(d / "lexicon.txt") if (d / "lexicon.txt").is_file() else {}
    untimed = read_ctm(d / "untimed/phones.ctm")
    untimed_words = read_ctm(d / "untimed/words.ctm")
    results = []
    with open(d / "text", encoding="utf-8") as f:
        for line in f:
            utt, *words = line.split()
            if utt not in untimed or utt not in untimed_words:
                print(f"speak_data: ERROR: {utt}: not in {d}/untimed", file=sys.stderr)
                return 1
            starts = [w.start for w in untimed_words[utt]]
            brk = {}
            for p in untimed[utt]:
                if p.symbol == "sp":
                    k = sum(1 for s in starts if s < p.start) - 1
                    if k >= 0:
                        brk[k] = "major" if p.end - p.start >= args.pause_major - 1e-6 else "minor"
            lengths = [len(lexicon.get(w, [w])) for w in words]
            try:
                results.append((utt, speak(words, brk, voice, lengths)))
            except SpeakError as e:
                print(f"speak_data: ERROR: {utt}: {e}", file=sys.stderr)
                return 1
    speech = Path(args.speech_dir)
    scp, audio_scp = [], []
    for utt, sp in results:  # the voice as eSpeak made it (muxed), and at 16 kHz for the aligner
        write_wav(speech / f"{utt}.wav", sp.samples, sp.rate)
        write_wav(speech / f"{utt}.16k.wav", resample_int16(sp.samples, sp.rate, 16000), 16000)
        audio_scp.append(f"{utt} {(speech / f'{utt}.wav').resolve()}\n")
        scp.append(f"{utt} {(speech / f'{utt}.16k.wav').resolve()}\n")
    if args.timing == "events":
        phones = [x for utt, sp in results for x in format_ctm_lines(utt, as_written(utt, sp.phones))]
        words = [x for utt, sp in results for x in format_ctm_lines(utt, as_written(utt, sp.words))]
        for path, lines in ((Path(args.align_dir) / "phones.ctm", phones), (Path(args.align_dir) / "words.ctm", words),
                            (d / "phones.ctm", phones)):
            with atomic_write(path) as f:
                f.writelines(lines)
    with atomic_write(d / "wav.scp") as f:
        f.writelines(scp)
    with atomic_write(d / "audio.scp") as f:
        f.writelines(audio_scp)
    total = sum(sp.duration for _, sp in results)
    print(f"speak_data: eSpeak NG {voice.name} (rate {voice.rate}, pitch {voice.pitch}) spoke {len(results)} "
          f"sentence(s), {total:.1f} s -> {speech}; phone timings: "
          f"{'its events' if args.timing == 'events' else 'to be aligned'}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Force-align the phones of each utterance of a wav.scp to its transcript with pocketsphinx.

Writes a phone CTM (41-symbol set, 10 ms resolution), a word CTM, and '<utt> <reason>' lines for
the utterances that failed (a word mismatch, no alignment, an unreadable wav); the stage counts
them against its 95% rule, so a failed utterance does not fail the job.
"""

import argparse
import sys

from tqdm import tqdm

from vsynth.align.sphinx import SAMPLE_RATE, AlignError, PhoneAligner
from vsynth.data.ctm import format_ctm_lines
from vsynth.media import MediaError, read_wav
from vsynth.utils.fileio import atomic_write, read_dict, read_table


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lexicon", help="pronunciations of words the dictionaries lack (the front end's lexicon.txt)")
    parser.add_argument("--retry-wide-beams", choices=("true", "false"), default="false",
                        help="search again with wide beams where the default ones find no alignment (synthetic "
                        "speech whose transcript is right; it would force a wrong transcript onto a recording)")
    parser.add_argument("wav_scp")
    parser.add_argument("text")
    parser.add_argument("phones_ctm_out")
    parser.add_argument("words_ctm_out")
    parser.add_argument("bad_out")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    text = read_dict(args.text)
    extra = None
    if args.lexicon:
        from vsynth.text.frontend import read_lexicon

        extra = read_lexicon(args.lexicon)
    aligner = PhoneAligner(extra, retry_wide=args.retry_wide_beams == "true")
    phone_lines, word_lines, bad = [], [], []
    wavs = read_table(args.wav_scp)
    for utt, wav in tqdm(wavs, desc="align_phones", mininterval=5):
        try:
            if utt not in text:
                raise AlignError(f"utterance {utt}: no transcript in {args.text}")
            samples, rate = read_wav(wav)
            if rate != SAMPLE_RATE:
                raise AlignError(f"utterance {utt}: {wav} is at {rate} Hz, expected {SAMPLE_RATE}")
            alignment = aligner.align(utt, samples, text[utt].split())
        except (AlignError, MediaError) as e:
            print(f"align_phones: WARNING: skipping {utt}: {e}", file=sys.stderr)
            bad.append(f"{utt} {e}\n")
            continue
        phone_lines += format_ctm_lines(utt, alignment.phones)
        word_lines += format_ctm_lines(utt, alignment.words)
    with atomic_write(args.phones_ctm_out) as f:
        f.writelines(phone_lines)
    with atomic_write(args.words_ctm_out) as f:
        f.writelines(word_lines)
    with atomic_write(args.bad_out) as f:
        f.writelines(bad)
    print(f"align_phones: aligned {len(wavs) - len(bad)} of {len(wavs)} utterances")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""The text front end: a file of sentences -> a data dir that holds only text, its pronunciations
and an untimed phone sequence, for the duration model (stage 10) to time.

Input: one sentence a line, ``<id> <sentence>`` with --ids true, else plain sentences whose ids are
``<prefix>-<line number>``. Writes into <out>: text (the normalised words), text.orig (each line as
given), utt2spk, spk2utt, lexicon.txt (the pronunciation used for each word, stressed), oov.txt
(the words only the letter-to-sound model knew), and untimed/ (a data dir of placeholder timings:
phones.ctm with sil at both ends and sp at each phrase break, words.ctm). Any bad line stops it
before anything is written, with one error per bad line naming it."""

import argparse
import re
import sys
from pathlib import Path

from vsynth.data.ctm import format_ctm_lines
from vsynth.text.frontend import Frontend, Lexicon, read_sentence_lines, write_lexicon
from vsynth.text.normalise import TextError
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--g2p", help="the letter-to-sound model (stage 10's g2p.npz) for words CMUdict lacks")
    parser.add_argument("--speaker", required=True, help="speaker id (utt2spk)")
    parser.add_argument("--ids", choices=("true", "false"), default="false", help="lines start with their id")
    parser.add_argument("--prefix", help="id prefix of plain lines (default: <speaker>-<file name>)")
    parser.add_argument("--pause-minor", type=float, default=0.15, help="shortest pause at , ; : etc., s")
    parser.add_argument("--pause-major", type=float, default=0.3, help="shortest pause at . ! ? inside a line, s")
    parser.add_argument("--pause-threshold", type=float, default=0.1, help="stage 6's phrase-splitting pause, s")
    parser.add_argument("sentences")
    parser.add_argument("out_dir")
    return parser


def _write(path: Path, lines: list[str]) -> None:
    with atomic_write(path) as f:
        f.writelines(lines)


def _line_order(message: str) -> int:
    m = re.match(r".*?:(\d+): ", message)
    return int(m.group(1)) if m else 0


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if min(args.pause_minor, args.pause_major) < args.pause_threshold:
        print(
            "text_frontend: ERROR: --pause-minor/--pause-major must be at least --pause-threshold "
            f"({args.pause_threshold} s), or a break would not start a phrase",
            file=sys.stderr,
        )
        return 1
    prefix = args.prefix or f"{args.speaker}-{Path(args.sentences).stem}"
    # Every bad line is reported, with its file, line and id, before anything is written.
    rows, lexicon = [], {}
    try:
        sentences, errors = read_sentence_lines(args.sentences, args.ids == "true", prefix)
    except OSError as e:
        print(f"text_frontend: ERROR: {e}", file=sys.stderr)
        return 1
    frontend = Frontend(Lexicon(args.g2p), args.pause_minor, args.pause_major)
    for utt, line, where in sentences:
        try:
            sent = frontend.sentence(utt, line)
            phones, words, prons = frontend.untimed(sent)
        except TextError as e:
            errors.append(f"{where}: {e}")
            continue
        rows.append((utt, line, sent, phones, words))
        lexicon.update(prons)
    if errors:
        errors.sort(key=_line_order)
        for e in errors:
            print(f"text_frontend: ERROR: {e}", file=sys.stderr)
        print(
            f"text_frontend: {len(errors)} bad line(s) in {args.sentences}; nothing written",
            file=sys.stderr,
        )
        return 1
    rows.sort(key=lambda r: r[0])
    out = Path(args.out_dir)
    untimed = out / "untimed"
    untimed.mkdir(parents=True, exist_ok=True)
    text = [f"{u} {' '.join(s.words)}\n" for u, _, s, _, _ in rows]
    utt2spk = [f"{u} {args.speaker}\n" for u, *_ in rows]
    for d in (out, untimed):
        _write(d / "text", text)
        _write(d / "utt2spk", utt2spk)
        _write(d / "spk2utt", [f"{args.speaker} {' '.join(u for u, *_ in rows)}\n"])
        write_lexicon(d / "lexicon.txt", lexicon)
    _write(out / "text.orig", [f"{u} {line.strip()}\n" for u, line, *_ in rows])
    _write(out / "oov.txt", [f"{w} {' '.join(p)}\n" for w, (p, src) in sorted(lexicon.items()) if src == "g2p"])
    _write(untimed / "phones.ctm", [ln for u, _, _, ph, _ in rows for ln in format_ctm_lines(u, ph)])
    _write(untimed / "words.ctm", [ln for u, _, _, _, wd in rows for ln in format_ctm_lines(u, wd)])
    oov = sum(src == "g2p" for _, src in lexicon.values())
    print(
        f"text_frontend: {len(rows)} sentences, {sum(len(r[2].words) for r in rows)} words "
        f"({len(lexicon)} distinct, {oov} from letter to sound) -> {out}"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

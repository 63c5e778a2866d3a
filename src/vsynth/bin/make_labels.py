"""Stage 6: HTS-style full-context labels (phone level, with phone and DV context) from the phone
CTM, a word CTM, the transcript and the DV CTM. Writes the phone tier <out>/lab/<utt>.lab and
<out>/labels.scp, the DV tier <out>/lab/<utt>.dv.lab and <out>/dv_labels.scp (utterances with DVs),
and <out>/bad ('<utt> <reason>' for utterances whose alignments do not fit together). Every later
stage reads these labels (vsynth.labels.context.load_labels), nothing else of the utterance's text."""

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from vsynth.data.ctm import read_ctm
from vsynth.labels.context import LabelError, StressLexicon, build_structure, dv_labels, full_context_labels
from vsynth.utils.fileio import atomic_write, read_dict


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pause-threshold", type=float, default=0.1, help="pauses (sp) this long split phrases, s")
    parser.add_argument("--dv-ctm", help="DV CTM (default: <data>/dv.ctm if present; 'none': phone-only labels)")
    parser.add_argument("data_dir")
    parser.add_argument("words_ctm")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    data, out = Path(args.data_dir), Path(args.out_dir)
    phones = read_ctm(data / "phones.ctm")
    words = read_ctm(args.words_ctm)
    text = read_dict(data / "text")
    dv_path = Path(args.dv_ctm) if args.dv_ctm else data / "dv.ctm"
    if args.dv_ctm and args.dv_ctm != "none" and not dv_path.is_file():
        print(f"make_labels: ERROR: no DV CTM {dv_path}", file=sys.stderr)
        return 1
    dvs = read_ctm(dv_path) if args.dv_ctm != "none" and dv_path.is_file() else {}
    extra = None
    if (data / "lexicon.txt").is_file():  # the front end's pronunciations: stress of letter-to-sound words
        from vsynth.text.frontend import read_lexicon

        extra = read_lexicon(data / "lexicon.txt")
    lexicon = StressLexicon(extra)
    (out / "lab").mkdir(parents=True, exist_ok=True)
    scp, dv_scp, bad = [], [], []
    for utt in tqdm(sorted(text), desc="make_labels", mininterval=5):
        try:
            if utt not in phones or utt not in words:
                raise LabelError(f"utterance {utt}: no phone or word alignment")
            st = build_structure(
                utt, phones[utt], words[utt], text[utt].split(), lexicon, args.pause_threshold, dvs.get(utt)
            )
        except LabelError as e:
            print(f"make_labels: WARNING: skipping {utt}: {e}", file=sys.stderr)
            bad.append(f"{utt} {e}\n")
            continue
        for lines, suffix, table in ((full_context_labels(st), ".lab", scp), (dv_labels(st), ".dv.lab", dv_scp)):
            path = (out / "lab" / f"{utt}{suffix}").resolve()
            if not lines:
                path.unlink(missing_ok=True)
                continue
            with atomic_write(path) as f:
                f.write("\n".join(lines) + "\n")
            table.append(f"{utt} {path}\n")
    for name, table in (("labels.scp", scp), ("dv_labels.scp", dv_scp)):
        with atomic_write(out / name) as f:
            f.writelines(table)
    with atomic_write(out / "bad") as f:
        f.writelines(bad)
    print(f"make_labels: {len(scp)} utterances labelled, {len(bad)} skipped")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

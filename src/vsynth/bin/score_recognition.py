"""Score a recognition (steps/recognise.sh's output) against a transcript and its forced alignment.

Writes a JSON of: the word error rate (pseudo-words of the phone loop count as errors, so a
recognition that fell back everywhere scores near 100%; none for the allphone mode, which has no
words), the phone error rate, the phone boundary agreement (see vsynth.align.evaluate), the share of
recordings that took the phone-loop fallback, and the recognition's real-time factor where the
step timed it.
"""

import argparse
import sys
from pathlib import Path

from vsynth.align.evaluate import error_rate, phone_boundary_agreement
from vsynth.data.ctm import read_ctm
from vsynth.phones import SHORT_PAUSE, SILENCE
from vsynth.utils.fileio import read_dict, write_json


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mode", required=True, help="the recognition mode, as shown in reports")
    parser.add_argument("--utt-list", help="score these utterances (first field a line; default: the transcript's)")
    parser.add_argument("--tolerance", type=float, default=0.04, help="boundary tolerance, s")
    parser.add_argument("ref_text")
    parser.add_argument("ref_phones_ctm")
    parser.add_argument("rec_dir", help="recognition dir: text, phones.ctm, recognition.tsv[, rtf]")
    parser.add_argument("out_json")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    rec = Path(args.rec_dir)
    ref_text = {u: t.split() for u, t in read_dict(args.ref_text).items()}
    if args.utt_list:
        keep = {ln.split()[0] for ln in Path(args.utt_list).read_text().splitlines() if ln.strip()}
        missing = sorted(keep - set(ref_text))
        if missing:
            print(
                f"score_recognition: ERROR: {args.ref_text} has no transcript of {' '.join(missing[:5])}",
                file=sys.stderr,
            )
            return 1
        ref_text = {u: t for u, t in ref_text.items() if u in keep}
    hyp_text = {u: t.split() for u, t in read_dict(rec / "text", allow_empty_value=True).items()}
    ref_phones = read_ctm(args.ref_phones_ctm)
    hyp_phones = read_ctm(rec / "phones.ctm")
    rows = [ln.rstrip("\n").split("\t") for ln in (rec / "recognition.tsv").read_text().splitlines()[1:]]
    refs = {u: [s.symbol for s in ref_phones[u] if s.symbol not in (SILENCE, SHORT_PAUSE)] for u in ref_text}
    hyps = {u: [s.symbol for s in v if s.symbol not in (SILENCE, SHORT_PAUSE)] for u, v in hyp_phones.items()}
    all_phone = all(r[1] == "allphone" for r in rows) and not any(r[2] == "true" for r in rows)
    scores = {
        "mode": args.mode,
        "utterances": len(ref_text),
        "recognised": len(hyp_text),
        "fallback_share": sum(r[2] == "true" for r in rows) / len(ref_text) if ref_text else float("nan"),
        "wer": None if all_phone else error_rate(ref_text, hyp_text),
        "per": error_rate(refs, hyps),
        "boundaries": phone_boundary_agreement({u: ref_phones[u] for u in ref_text}, hyp_phones, args.tolerance),
    }
    if (rec / "rtf").is_file():
        scores["rtf"] = float((rec / "rtf").read_text())
    write_json(scores, args.out_json)
    wer = "-" if scores["wer"] is None else f"{100 * scores['wer']['rate']:.1f}%"
    b = scores["boundaries"]
    print(
        f"score_recognition: {args.mode}: WER {wer}, PER {100 * scores['per']['rate']:.1f}%, "
        f"boundaries {b['mean_abs_diff_ms']:.1f} ms mean, {100 * b['within_tolerance']:.1f}% within "
        f"{b['tolerance_ms']:.0f} ms ({b['matched']} of {b['phones']} phones matched), "
        f"fallback {100 * scores['fallback_share']:.0f}%"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

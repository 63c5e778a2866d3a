"""How well eSpeak NG's own timings agree with its audio: each sentence spoken by eSpeak NG
(vsynth.speak), its phones and words as eSpeak's events time them, against the same audio aligned
independently by stage 1's forced aligner (pocketsphinx, the front end's pronunciations). Phones
are matched by edit distance (vsynth.align.evaluate; those in both compared at their start and
end), words one to one. Prints a table and writes the figures as JSON.

  speak_timing [--voices en-us,en-gb] [--text data/test/text] [--num-text 10] <package> <sentences.txt> <out.json>
      <sentences.txt>: one typed sentence a line; --text: a Kaldi text file whose first --num-text
      sentences are added (GRID's test set)
"""

import argparse
import json
import sys

import numpy as np

from vsynth.align.evaluate import edit_alignment
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voices", default="en-us,en-gb", help="eSpeak NG voices, comma-separated")
    parser.add_argument("--text", default="", help="a Kaldi text file (utt word ...) whose sentences are added")
    parser.add_argument("--num-text", type=int, default=10, help="how many sentences of --text")
    parser.add_argument("--tolerance-ms", type=float, default=40.0)
    parser.add_argument("--lag-ms", type=float, help="the events' lag taken off their times (default: "
                        "vsynth.speak.EVENT_LAG_S; 0 measures it)")
    parser.add_argument("--closure-ms", type=float, help="a voiceless stop's further lag (default: "
                        "vsynth.speak.STOP_CLOSURE_S; 0 measures it)")
    parser.add_argument("--by-phone", action="store_true", help="also the signed start differences by phone")
    parser.add_argument("--reference-data", default="", help="a data dir with tracked feats.scp and phones.ctm: "
                        "the real speaker's closure timing against its own aligned phones, for comparison")
    parser.add_argument("package")
    parser.add_argument("sentences")
    parser.add_argument("json_out")
    return parser


def _speech(segs):
    return [s for s in segs if s.symbol not in ("sil", "sp")]


def compare(events_phones, events_words, aligned_phones, aligned_words) -> dict:
    """Signed differences (events - aligned, s) at the matched phones' starts and ends, and at the
    words' starts and ends (where the word sequences agree)."""
    e, a = _speech(events_phones), _speech(aligned_phones)
    _, hits = edit_alignment([s.symbol for s in a], [s.symbol for s in e])
    phone_d = [x for i, j in hits for x in (e[j].start - a[i].start, e[j].end - a[i].end)]
    starts = [(e[j].symbol, e[j].start - a[i].start) for i, j in hits]
    ew, aw = _speech(events_words), _speech(aligned_words)
    word_d = []
    if [w.symbol for w in ew] == [w.symbol for w in aw]:
        word_d = [x for p, q in zip(ew, aw) for x in (p.start - q.start, p.end - q.end)]
    return {"phones": len(a), "matched": len(hits), "phone_diffs": phone_d, "word_diffs": word_d, "starts": starts}


BILABIALS = ("p", "b", "m")


def closure_offsets(opening: np.ndarray, rate: float, phones, window: float = 0.06) -> list[float]:
    """For each bilabial of ``phones`` (s), the time of the lips' smallest opening (a curve at
    ``rate``, frame k at (k + 0.5) / rate) within the phone and ``window`` s either side, less the
    phone's centre."""
    out = []
    t = (np.arange(len(opening)) + 0.5) / rate
    for p in phones:
        if p.symbol not in BILABIALS:
            continue
        inside = np.flatnonzero((t >= p.start - window) & (t <= p.end + window))
        if inside.size:
            out.append(float(t[inside[np.argmin(opening[inside])]] - 0.5 * (p.start + p.end)))
    return out


def summary(diffs: list[float], tol: float) -> dict:
    d = np.asarray(diffs)
    if not d.size:
        return {"boundaries": 0}
    return {"boundaries": int(d.size), "mean_abs_ms": float(np.abs(d).mean() * 1000),
            "median_abs_ms": float(np.median(np.abs(d)) * 1000), "mean_signed_ms": float(d.mean() * 1000),
            "median_signed_ms": float(np.median(d) * 1000),
            "within": float((np.abs(d) <= tol + 1e-9).mean())}


def main(argv=None) -> int:
    from vsynth.align.sphinx import SAMPLE_RATE, AlignError, PhoneAligner
    from vsynth.animation import mouth_curves
    from vsynth.api import Synthesizer
    from vsynth.data.ctm import as_written
    from vsynth.labels.context import StressLexicon
    from vsynth.media import resample_int16
    from vsynth.speak import Voice, speak

    args = get_parser().parse_args(argv)
    tol = args.tolerance_ms / 1000
    import vsynth.speak

    if args.lag_ms is not None:
        vsynth.speak.EVENT_LAG_S = args.lag_ms / 1000
    if args.closure_ms is not None:
        vsynth.speak.STOP_CLOSURE_S = args.closure_ms / 1000
    sentences = [line.strip() for line in open(args.sentences, encoding="utf-8") if line.strip()]
    if args.text:
        with open(args.text, encoding="utf-8") as f:
            sentences += [" ".join(line.split()[1:]) for line in f if line.strip()][: args.num_text]
    synth = Synthesizer.load(args.package)
    out = {"sentences": len(sentences), "tolerance_ms": args.tolerance_ms,
           "event_lag_ms": 1000 * vsynth.speak.EVENT_LAG_S, "stop_closure_ms": 1000 * vsynth.speak.STOP_CLOSURE_S,
           "voices": {}}
    for name in args.voices.split(","):
        voice = Voice(name)
        rows, matched, total, failed, closures, by_phone = [], 0, 0, [], [], {}
        pd, wd = [], []
        for k, text in enumerate(sentences):
            utt = f"s{k:02d}"
            sent, _, _, prons = synth._front_end(utt, text)
            speech = speak(sent.words, sent.breaks, voice, [len(prons[w][0]) for w in sent.words])
            aligner = PhoneAligner({w: p for w, (p, _) in prons.items()}, retry_wide=True)
            try:
                al = aligner.align(utt, resample_int16(speech.samples, speech.rate, SAMPLE_RATE), sent.words)
            except AlignError as e:
                print(f"speak_timing: WARNING: {name}: {text!r}: {e}", file=sys.stderr)
                failed.append(text)
                continue
            c = compare(speech.phones, speech.words, al.phones, al.words)
            anim = synth._animate(utt, sent.words, as_written(utt, speech.phones), as_written(utt, speech.words),
                                  StressLexicon({w: p for w, (p, _) in prons.items()}), "espeak", [])
            opening = mouth_curves(anim.landmarks(), synth._neutral, synth._unit[0])["lip_opening"]
            closures += closure_offsets(opening, anim.rate, al.phones)
            matched += c["matched"]
            total += c["phones"]
            pd += c["phone_diffs"]
            wd += c["word_diffs"]
            for ph, d in c["starts"]:
                by_phone.setdefault(ph, []).append(d)
            rows.append({"utt": utt, "text": text, "espeak_text": speech.text, "duration_s": speech.duration,
                         **summary(c["phone_diffs"], tol)})
        out["voices"][name] = {"phones": summary(pd, tol), "words": summary(wd, tol),
                               "phones_matched": matched / total if total else float("nan"), "sentences": rows,
                               "mouth_closure": summary(closures, tol),
                               "starts_by_phone": {ph: summary(d, tol) for ph, d in sorted(by_phone.items())},
                               "not_aligned": failed}
        p, w = out["voices"][name]["phones"], out["voices"][name]["words"]
        print(f"speak_timing: {name}: {len(rows)} of {len(sentences)} sentences aligned; phone boundaries "
              f"({100 * matched / total:.0f}% of the aligned phones matched): mean |diff| {p['mean_abs_ms']:.1f} ms "
              f"(median {p['median_abs_ms']:.1f}; signed: mean {p['mean_signed_ms']:+.1f}, median "
              f"{p['median_signed_ms']:+.1f}), {100 * p['within']:.1f}% within {args.tolerance_ms:.0f} ms; word "
              f"boundaries: mean |diff| {w.get('mean_abs_ms', float('nan')):.1f} ms, "
              f"{100 * w.get('within', float('nan')):.1f}% within", file=sys.stderr)
        if args.by_phone:
            for ph, d in sorted(by_phone.items(), key=lambda x: -len(x[1])):
                print(f"speak_timing: {name}: {ph:3s} starts: {len(d):3d}, signed median "
                      f"{1000 * np.median(d):+.0f} ms, mean {1000 * np.mean(d):+.1f} ms", file=sys.stderr)
            stops = [x for ph in vsynth.speak.VOICELESS_STOPS for x in by_phone.get(ph, [])]
            if stops:
                print(f"speak_timing: {name}: voiceless stops' starts ({len(stops)}): signed median "
                      f"{1000 * np.median(stops):+.0f} ms, mean {1000 * np.mean(stops):+.1f} ms", file=sys.stderr)
        c = out["voices"][name]["mouth_closure"]
        print(f"speak_timing: {name}: the animated lips' closure at {c['boundaries']} bilabials of the aligned "
              f"phones: {c['mean_signed_ms']:+.1f} ms from the phone's centre on average (mean |diff| "
              f"{c['mean_abs_ms']:.1f} ms), {100 * c['within']:.1f}% within {args.tolerance_ms:.0f} ms",
              file=sys.stderr)
    if args.reference_data:
        from vsynth.data.ctm import read_ctm
        from vsynth.utils.kaldi_io import iter_scp

        phones = read_ctm(f"{args.reference_data}/phones.ctm")
        closures = []
        for utt, feats in iter_scp(f"{args.reference_data}/feats.scp"):
            pts = synth._to_points(np.asarray(feats))
            opening = mouth_curves(pts, synth._neutral, synth._unit[0])["lip_opening"]
            closures += closure_offsets(opening, synth.rate, phones.get(utt, []))
        c = summary(closures, tol)
        out["reference"] = {"data": args.reference_data, "mouth_closure": c}
        print(f"speak_timing: the real speaker ({args.reference_data}, tracked): closure at {c['boundaries']} "
              f"bilabials {c['mean_signed_ms']:+.1f} ms from the aligned phone's centre on average (mean |diff| "
              f"{c['mean_abs_ms']:.1f} ms), {100 * c['within']:.1f}% within {args.tolerance_ms:.0f} ms",
              file=sys.stderr)
    with atomic_write(args.json_out) as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

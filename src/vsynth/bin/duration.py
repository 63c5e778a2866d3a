"""Stage 10: the phone duration model (src/vsynth/duration/model.py).

train <train-labels> <dev-labels> <out>     the network (<out>/duration.pt), early-stopped on dev
score <out> name=<label-dir> ...            RMSE, correlation and total-duration error against the
                                            labels' (forced-alignment) durations, with the per-phone
                                            mean baseline: <out>/scores.json, <out>/report.md, or with
                                            --out-dir <dir> (a new set) there, the model's left as is
predict <out> <untimed-dir> <untimed-labels> <align-out>
                                            times the text front end's phone sequence: writes
                                            <align-out>/{phones,words}.ctm (a pause keeps at least its
                                            untimed length, the front end's floor)
"""

import argparse
import sys
from pathlib import Path

from vsynth.corpus.info import header_lines
from vsynth.data.ctm import format_ctm_lines, read_ctm
from vsynth.duration.model import (
    DurationError,
    evaluate,
    load_duration_config,
    load_duration_model,
    read_label_dir,
    time_utterance,
    train,
)
from vsynth.features.generalise import clip_warning
from vsynth.utils.fileio import atomic_write, write_json


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train")
    p.add_argument("--config", required=True)
    p.add_argument("--questions", required=True)
    p.add_argument("train_labels")
    p.add_argument("dev_labels")
    p.add_argument("out_dir")
    p = sub.add_parser("score")
    p.add_argument("--out-dir", dest="report_dir", default="",
                   help="where report.md and scores.json go (default: the model's dir)")
    p.add_argument("out_dir")
    p.add_argument("sets", nargs="+", help="name=<label dir>")
    p = sub.add_parser("predict")
    p.add_argument("out_dir")
    p.add_argument("untimed_dir", help="the front end's untimed/ (phones.ctm, words.ctm)")
    p.add_argument("untimed_labels", help="stage-6 labels of the untimed dir")
    p.add_argument("align_out")
    return parser


def _train(args) -> int:
    config = load_duration_config(args.config)
    tr, dv = read_label_dir(args.train_labels), read_label_dir(args.dev_labels)
    log(
        f"duration: {sum(len(u.labels) for u in tr.values())} training phones in {len(tr)} utterances, "
        f"{sum(len(u.labels) for u in dv.values())} dev phones"
    )
    model, history = train(config, args.questions, tr, dv, log)
    out = Path(args.out_dir)
    model.save(out / "duration.pt")  # atomic (fileio.save_torch)
    write_json(history, out / "train.json")
    log(f"duration: best dev RMSE {history['best_dev_rmse_ms']:.1f} ms after {history['epochs']} epochs")
    return 0


def _score(args) -> int:
    out = Path(args.out_dir)
    model = load_duration_model(out / "duration.pt", out)
    scores, scored = {}, []
    for item in args.sets:
        name, _, path = item.partition("=")
        utts = read_label_dir(path)
        scores[name] = evaluate(model, utts)
        scored.append(f"{name}: {len(utts)} utterances, labels {path}")
    report = Path(args.report_dir) if args.report_dir else out
    report.mkdir(parents=True, exist_ok=True)
    write_json(scores, report / "scores.json")
    rows = []
    for name, s in scores.items():
        for system, label in (("dnn", "duration DNN"), ("baseline", "per-phone mean")):
            f = s[system]
            rows.append(
                f"| {name} | {label} | {f['rmse_ms']:.1f} | {f['correlation']:.3f} | {f['rmse_ms_speech']:.1f} | "
                f"{f['correlation_speech']:.3f} | {f['total_abs_error_ms']:.0f} ({f['total_abs_error_pct']:.1f}%) | "
                f"{f['total_error_ms']:+.0f} |"
            )
    lines = [
        "# Phone durations predicted from the text's labels, against the forced alignment",
        "",
        *header_lines(scored=scored if args.report_dir else None),
        "Every phone of each utterance's aligned phone sequence, silences and pauses included; 'speech' leaves out "
        "sil and sp. Total: the mean absolute error of each utterance's summed duration (and in % of it), and the "
        "mean signed error (+: too long).",
        "",
        "| set | model | RMSE (ms) | correlation | RMSE, speech (ms) | correlation, speech | total, abs. error (ms) "
        "| total, mean error (ms) |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    with atomic_write(report / "report.md") as f:
        f.write("\n".join(lines))
    for name, s in scores.items():
        print(
            f"duration: {name}: RMSE {s['dnn']['rmse_ms']:.1f} ms (baseline {s['baseline']['rmse_ms']:.1f}), "
            f"correlation {s['dnn']['correlation']:.3f} ({s['baseline']['correlation']:.3f})"
        )
    return 0


def _predict(args) -> int:
    out = Path(args.out_dir)
    model = load_duration_model(out / "duration.pt", out)
    untimed = Path(args.untimed_dir)
    phones, words = read_ctm(untimed / "phones.ctm"), read_ctm(untimed / "words.ctm")
    utts = read_label_dir(args.untimed_labels)
    feat = model.featuriser()
    phone_lines, word_lines = [], []
    for utt in sorted(phones):
        if utt not in utts:
            raise DurationError(f"utterance {utt}: no labels in {args.untimed_labels}")
        timed, new_words, outside, detail = time_utterance(model, utts[utt], phones[utt], words.get(utt, []), feat)
        if outside.any():
            log(clip_warning("duration", utt, int(outside.sum()), len(outside), "phones", detail))
        phone_lines += format_ctm_lines(utt, timed)
        word_lines += format_ctm_lines(utt, new_words)
    align = Path(args.align_out)
    align.mkdir(parents=True, exist_ok=True)
    for name, lines in (("phones.ctm", phone_lines), ("words.ctm", word_lines)):
        with atomic_write(align / name) as f:
            f.writelines(lines)
    total = sum(float(ln.split()[3]) for ln in phone_lines)
    print(f"duration: timed {len(phones)} utterances, {total:.1f} s in all -> {align}")
    return 0


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        return {"train": _train, "score": _score, "predict": _predict}[args.command](args)
    except (DurationError, FileNotFoundError) as e:
        print(f"duration: ERROR: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

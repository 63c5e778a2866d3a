"""Stages 8-9: the HSMM baseline (src/vsynth/hsmm/model.py).

  hsmm train [--config conf/hsmm.yaml] [--questions <hed>] <label-dir> <data-dir> <exp-dir>
      -> <exp>/{model.npz,train.json,report.md}
  hsmm synth [--timing labels|model] [--gv true|false] <exp-dir> <label-dir> <out-dir>
      -> <out>/feats.{ark,scp} (static AAM trajectories at the labels' frame rate), <out>/durations.txt

Training reads the labels of <label-dir> (stage 6's, phone tier) and the AAM features of
<data-dir>/feats.scp; utterances whose labels do not parse or do not fit their features are skipped
and named, and fewer than min_share of them getting through is an error. Synthesis reads the labels
alone: ``--timing labels`` keeps their phone timings (the aligned-timing condition of Table 5),
``--timing model`` takes the duration tree's.
"""

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.data.datadir import stream_frame_rate, write_frame_rate
from vsynth.hsmm.model import (
    HsmmError,
    attach_features,
    generate,
    load_hsmm_config,
    load_model,
    read_label_dir,
    train,
)
from vsynth.labels.questions import QuestionFileError
from vsynth.utils.fileio import atomic_write, write_json
from vsynth.utils.kaldi_io import write_ark


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train")
    t.add_argument("--config", default="conf/hsmm.yaml")
    t.add_argument("--questions", default="conf/questions/questions_vsynth.hed")
    t.add_argument("--no-progress", action="store_true")
    t.add_argument("label_dir")
    t.add_argument("data_dir")
    t.add_argument("exp_dir")
    s = sub.add_parser("synth")
    s.add_argument("--timing", choices=("labels", "model"), default="labels")
    s.add_argument("--gv", choices=("true", "false", "config"), default="config")
    s.add_argument("exp_dir")
    s.add_argument("label_dir")
    s.add_argument("out_dir")
    return parser


def _log(msg: str) -> None:
    print(msg, flush=True)


def _check_share(kept: int, bad: list[str], where: str, min_share: float) -> None:
    for b in bad:
        print(f"hsmm: WARNING: skipped: {b}", file=sys.stderr)
    total = kept + len(bad)
    if total == 0 or kept < min_share * total:
        raise HsmmError(f"{where}: only {kept} of {total} utterances usable (need {min_share:.0%})")


def cmd_train(args) -> int:

    config = load_hsmm_config(args.config)
    config = replace(config, frame_rate=stream_frame_rate(args.data_dir, config.frame_rate, args.config))
    utts, bad = read_label_dir(args.label_dir, config.frame_rate)
    utts, bad2 = attach_features(utts, args.data_dir, config.tolerance)
    _check_share(len(utts), bad + bad2, f"{args.label_dir} with {args.data_dir}", config.min_share)
    _log(f"hsmm: training on {len(utts)} utterances of {args.label_dir} ({sum(u.num_frames for u in utts)} frames)")
    model, report = train(utts, config, args.questions, log=_log, progress=not args.no_progress)
    exp = Path(args.exp_dir)
    exp.mkdir(parents=True, exist_ok=True)
    model.save(exp / "model.npz")
    report["skipped"] = bad + bad2
    write_json(report, exp / "train.json")
    with atomic_write(exp / "report.md") as f:
        f.write(render_report(report, args))
    t, c = report["timings"]["total_s"], report["cpu_timings"]["total_s"]
    _log(
        f"hsmm: trained in {t:.0f} s ({c:.0f} s of CPU): {report['total_state_leaves']} state leaves, "
        f"{report['leaves']['duration']} duration leaves, from {report['contexts']} contexts"
    )
    return 0


def render_report(report: dict, args) -> str:
    lines = [
        "# HSMM baseline (stages 8-9)",
        "",
        *header_lines(),
        f"Trained on {report['utterances']} utterances of `{args.label_dir}` ({report['frames']} frames, "
        f"{report['phones']} phones, {report['contexts']} distinct full contexts), with `{args.config}` and "
        f"`{args.questions}` ({report['questions']} questions, {report['questions_true_of_training_contexts']} "
        "true of some training context).",
        "",
        "## Trees (MDL)",
        "",
        "| tree | leaves | splits | log-likelihood gain | MDL threshold | most used questions |",
        "|---|---|---|---|---|---|",
    ]
    for tr in report["trees"]:
        top = ", ".join(f"{q} ({n})" for q, n in tr["top_questions"][:5])
        lines.append(
            f"| {tr['tree']} | {tr['leaves']} | {tr['splits']} | {tr['loglik_gain']:.0f} | "
            f"{tr['mdl_threshold']:.1f} | {top} |"
        )
    lines += [
        "",
        f"Total: {report['total_state_leaves']} state leaves (5 trees) and {report['leaves']['duration']} "
        "duration leaves.",
        "",
        "## Log likelihood per frame across the passes",
        "",
        "| stage | pass | log likelihood per frame | utterances left out |",
        "|---|---|---|---|",
    ]
    for h in report["history"]:
        lines.append(f"| {h['stage']} | {h['pass']} | {h['loglik_per_frame']:.3f} | {h.get('failed', 0)} |")
    t = report["timings"]
    lines += [
        "",
        "The Viterbi passes of the initialisation score the best segmentation inside each aligned phone; "
        "the other passes score every segmentation within the phone windows (forward-backward).",
        "",
        "## Training time",
        "",
        "| step | seconds (wall) | seconds (CPU) |",
        "|---|---|---|",
    ]
    cpu = report.get("cpu_timings", {})
    lines += [f"| {k[:-2].replace('_', ' ')} | {v:.1f} | {cpu.get(k, float('nan')):.1f} |" for k, v in t.items()]
    lines += [
        "",
        "Wall time exceeds CPU time where the training waited for the processor (in a full run it trains at "
        "stage 8 beside the networks).",
    ]
    if report["monophone_states_without_data"]:
        lines += [
            "",
            "Monophone states with no training data (global mean and variance, floored): "
            + ", ".join(report["monophone_states_without_data"]),
        ]
    return "\n".join(lines) + "\n"


def cmd_synth(args) -> int:
    exp = Path(args.exp_dir)
    if not (exp / "model.npz").is_file():
        raise HsmmError(f"{exp / 'model.npz'}: no HSMM (hsmm train writes it)")
    model = load_model(exp / "model.npz")
    gv = None if args.gv == "config" else args.gv == "true"
    utts, bad = read_label_dir(args.label_dir, model.config.frame_rate)
    _check_share(len(utts), bad, args.label_dir, model.config.min_share)
    items, durs = [], []
    t0 = time.time()
    for u in utts:
        frames = (u.ends - u.starts) if args.timing == "labels" else None
        statics, got = generate(model, u.contexts, frames, gv)
        items.append((u.utt, statics.astype(np.float32)))
        durs.append(f"{u.utt} {' '.join(str(int(d)) for d in got)}\n")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_ark(out / "feats", items)
    write_frame_rate(out, model.config.frame_rate)
    with atomic_write(out / "durations.txt") as f:
        f.writelines(durs)
    (out / "synth.json").write_text(
        json.dumps({"timing": args.timing, "gv": bool(model.config.gv if gv is None else gv), "utterances": len(items)})
        + "\n"
    )
    _log(
        f"hsmm: synthesised {len(items)} utterances of {args.label_dir} ({args.timing} timing) "
        f"in {time.time() - t0:.1f} s"
    )
    return 0


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        return cmd_train(args) if args.command == "train" else cmd_synth(args)
    except (HsmmError, QuestionFileError, ValueError, FileNotFoundError) as e:
        print(f"hsmm: ERROR: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

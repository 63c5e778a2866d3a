"""Stage 5: DVs predicted from the time-aligned phones.

dv_predict train [--config C] <train-labels> <train-dv.ctm> <dev-labels> <dev-dv.ctm> <dv_model.npz> <exp>
    classifier + decoder on the training set's oracle DVs, decoder weights tuned on dev, and the
    training set's own predicted DVs by a jackknife: <exp>/{predictor.pt,tuning.json,baseline.json,
    train/dv.ctm}
dv_predict predict <predictor.pt> <label-dir> <out-dir>
    <out-dir>/dv.ctm of every utterance of a label dir (its phone tier only), <out-dir>/bad
dv_predict score [--out-dir <dir>] <exp> <name>=<oracle-dv.ctm>,<predicted-dv.ctm>,<label-dir> ...
    <exp>/{report.md,scores.json} (or <dir>/...: a new set scored without touching the model's own
    report): the predictor and the phone baseline against the oracle DVs
"""

import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from vsynth.data.ctm import read_ctm, write_ctm  # noqa: E402
from vsynth.data.datadir import stream_rate  # noqa: E402
from vsynth.dnn.systems import system_groups  # noqa: E402
from vsynth.dv import predict as P  # noqa: E402
from vsynth.dv.learn import dv_symbol, load_dv_config, load_dv_model  # noqa: E402
from vsynth.features.frames import uses_dvs  # noqa: E402
from vsynth.labels.context import LabelError  # noqa: E402
from vsynth.utils.fileio import atomic_write, write_json  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train")
    t.add_argument("--config", required=True, help="conf/dvpred.yaml")
    t.add_argument("--features-dir", default="conf/features")
    t.add_argument("--frame-rate", type=float, help="rate of the modelling streams (default: the DV model's)")
    for name in ("train_labels", "train_dvs", "dev_labels", "dev_dvs", "dv_model", "exp_dir"):
        t.add_argument(name)
    f = sub.add_parser("fold")
    f.add_argument("--fold", type=int, required=True, help="1-based")
    f.add_argument("--config", required=True)
    f.add_argument("--features-dir", default="conf/features")
    f.add_argument("--frame-rate", type=float, help="default: the DV model's")
    for name in ("train_labels", "train_dvs", "dv_model", "exp_dir"):
        f.add_argument(name)
    m = sub.add_parser("merge")
    m.add_argument("exp_dir")
    p = sub.add_parser("predict")
    p.add_argument("--min-fraction", type=float, default=0.95, help="fewest share of utterances accepted")
    p.add_argument("predictor")
    p.add_argument("label_dir")
    p.add_argument("out_dir")
    s = sub.add_parser("score")
    s.add_argument("--out-dir", default="", help="where report.md and scores.json go (default: the predictor's dir)")
    s.add_argument("exp_dir")
    s.add_argument("sets", nargs="+", help="name=oracle-dv.ctm,predicted-dv.ctm,label-dir")
    return parser

def _train(args, log) -> int:
    config, system, names = _setup(args)
    if uses_dvs(system.groups):
        raise ValueError(f"feature system {config.features} has DV features; the predictor's inputs are phones only")
    exp = Path(args.exp_dir)
    (exp / "train").mkdir(parents=True, exist_ok=True)
    timings = {}
    t0 = time.time()
    train, dev = P.phone_structures(args.train_labels), P.phone_structures(args.dev_labels)
    train_dvs, dev_dvs = read_ctm(args.train_dvs), read_ctm(args.dev_dvs)
    log(f"{len(train)} training and {len(dev)} dev utterances, {len(names)} DVs, inputs: system {config.features}")
    predictor = P.fit(config, system, train, train_dvs, names, args.frame_rate, log=log)
    timings["classifier (all training utterances)"] = time.time() - t0
    t0 = time.time()
    trials = P.tune(predictor, dev, dev_dvs, log)
    timings["decoder weights on dev"] = time.time() - t0
    log(f"decoder weights: {predictor.weights}")
    predictor.save(exp / "predictor.pt")
    write_json({"trials": trials, "best": predictor.weights}, exp / "tuning.json")
    write_json(P.phone_baseline(train, train_dvs, args.frame_rate), exp / "baseline.json")
    write_json(timings, exp / "timings.json")
    return 0

def _setup(args):
    dv_config = Path(args.dv_model).parent / "dv.yaml"  # stage 4's resolved settings, beside its model
    config = P.load_predictor_config(args.config, load_dv_config(dv_config).min_length_ms)
    if args.frame_rate is None:
        args.frame_rate = stream_rate(args.dv_model)  # the frame_rate stage 4 writes beside it
    system = system_groups(args.features_dir, config.features)
    names = [dv_symbol(k) for k in range(len(load_dv_model(args.dv_model).centroids))]
    return config, system, names

def _fold(args, log) -> int:
    config, system, names = _setup(args)
    exp = Path(args.exp_dir)
    weights = P.load_predictor(exp / "predictor.pt").weights  # tuned on dev by "train"
    t0 = time.time()
    train = P.phone_structures(args.train_labels)
    jack, bad = P.jackknife(
        config, system, train, read_ctm(args.train_dvs), names, args.frame_rate, weights, log, [args.fold - 1]
    )
    (exp / "train").mkdir(parents=True, exist_ok=True)
    write_ctm(exp / "train" / f"fold.{args.fold}.ctm", jack)
    with atomic_write(exp / "train" / f"fold.{args.fold}.bad") as f:
        f.writelines(f"{u} {why}\n" for u, why in sorted(bad.items()))
    with atomic_write(exp / "train" / f"fold.{args.fold}.json") as f:
        json.dump({"seconds": time.time() - t0, "utterances": len(jack), "skipped": len(bad)}, f)
    log(f"jackknife fold {args.fold}: predicted DVs of {len(jack)} utterances, {len(bad)} skipped")
    return 0

def _merge(args, log) -> int:
    exp = Path(args.exp_dir)
    folds = sorted((exp / "train").glob("fold.*.ctm"), key=lambda p: int(p.name.split(".")[1]))
    if not folds:
        raise FileNotFoundError(f"{exp}/train: no fold.*.ctm (run dv_predict fold)")
    ctm, bad, seconds = {}, [], 0.0
    for path in folds:
        ctm.update(read_ctm(path))
        bad += (path.with_suffix(".bad")).read_text().splitlines(keepends=True)
        seconds += json.loads(path.with_suffix(".json").read_text())["seconds"]
    write_ctm(exp / "train" / "dv.ctm", ctm)
    with atomic_write(exp / "train" / "bad") as f:
        f.writelines(sorted(bad))
    timings = json.loads((exp / "timings.json").read_text())
    timings[f"jackknife, {len(folds)} folds (sum over the fold jobs)"] = seconds
    write_json(timings, exp / "timings.json")
    log(f"training set: predicted DVs of {len(ctm)} utterances by a {len(folds)}-fold jackknife, {len(bad)} skipped")
    return 0

def _predict(args, log) -> int:
    predictor = P.load_predictor(args.predictor)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    structures = P.phone_structures(args.label_dir)
    pred, bad = predictor.predict(structures, log)
    if len(pred) < args.min_fraction * len(structures):
        for utt, why in sorted(bad.items()):
            log(f"utterance {utt} has no predicted DVs: {why}")
        raise ValueError(
            f"{args.label_dir}: only {len(pred)} of {len(structures)} utterances have a DV path; "
            f"{out / 'dv.ctm'} is left as it was"
        )
    write_ctm(out / "dv.ctm", pred)
    with atomic_write(out / "bad") as f:
        f.writelines(f"{u} {why}\n" for u, why in sorted(bad.items()))
    seconds = sum(st.phones[-1].end for st in structures.values())
    log(
        f"{args.label_dir}: predicted DVs of {len(pred)} utterances, {len(bad)} skipped, in {time.time() - t0:.1f} s "
        f"for {seconds:.0f} s of speech"
    )
    return 0

def _score(args, log) -> int:
    exp = Path(args.exp_dir)
    table = json.loads((exp / "baseline.json").read_text())
    rate = P.load_predictor(exp / "predictor.pt").rate
    figures, scored = {}, []
    for item in args.sets:
        name, _, rest = item.partition("=")
        oracle_path, pred_path, label_dir = rest.split(",")
        oracle, pred = read_ctm(oracle_path), read_ctm(pred_path)
        structures = P.phone_structures(label_dir)
        base = {u: P.baseline_segments(st, table) for u, st in structures.items() if u in oracle}
        scored.append(f"{name}: {len(base)} utterances, DVs {oracle_path}, labels {label_dir}")
        figures[name] = {"predictor": P.compare(oracle, pred, rate), "phone baseline": P.compare(oracle, base, rate)}
        f = figures[name]["predictor"]
        log(
            f"{name}: frame accuracy {f['frame_accuracy']:.3f}, boundary P/R {f['boundary_precision']:.3f}/"
            f"{f['boundary_recall']:.3f}, {f['dvs_per_second_predicted']:.2f} DVs/s "
            f"(oracle {f['dvs_per_second_oracle']:.2f}); "
            f"baseline frame accuracy {figures[name]['phone baseline']['frame_accuracy']:.3f}"
        )
    trials = json.loads((exp / "tuning.json").read_text())["trials"]
    timings = json.loads((exp / "timings.json").read_text()) if (exp / "timings.json").is_file() else {}
    out = Path(args.out_dir) if args.out_dir else exp
    out.mkdir(parents=True, exist_ok=True)
    write_json(figures, out / "scores.json")
    P.write_report(figures, out / "report.md", trials, timings, scored if args.out_dir else None)
    return 0

def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    log = P.log_to()
    try:
        commands = {"train": _train, "fold": _fold, "merge": _merge, "predict": _predict, "score": _score}
        return commands[args.command](args, log)
    except (LabelError, ValueError, FileNotFoundError) as e:
        print(f"dv_predict: ERROR: {e}", file=sys.stderr)
        return 1

if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Stages 8-9: the Cohen–Massaro dominance model (src/vsynth/dominance/), its dominance parameters
sampled by emcee.

  dominance train [--config conf/dominance.yaml] <data-dir> <exp-dir>
      <data-dir>/{phones.ctm,feats.scp} (aligned phones, tracked AAM frames)
      -> <exp>/{model.npz,fit.json,report.md,posterior.png,posterior.npz}
  dominance synth <exp-dir> <data-dir> <out-dir>
      <data-dir>/phones.ctm (phone timings only) -> <out>/feats.{ark,scp} at the model's frame rate

Training utterances whose phones and frames disagree are named and skipped (fewer than min_share
getting through is an error). A killed fit resumes from <exp>/chain.npz (its checkpoint).
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import stream_frame_rate, write_frame_rate
from vsynth.dominance.fit import DominanceModel, fit, load_training, posterior_samples
from vsynth.dominance.model import PARAMS, DominanceError, dominance_curve, load_dominance_config
from vsynth.utils.fileio import atomic_write, read_table, write_json
from vsynth.utils.kaldi_io import write_ark

START = {  # how the walkers started, by fit.json's laplace_start
    "full": "the Laplace approximation at",
    "diagonal": "each coordinate's curvature (the Hessian is not negative definite) at",
    "none": "a small ball around",
}
PLOTTED = ("bilabial", "rounded_vowel", "open_vowel", "lingual")  # the posterior plot's classes, where present


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train")
    t.add_argument("--config", default="conf/dominance.yaml")
    t.add_argument("--no-progress", action="store_true")
    t.add_argument("data_dir")
    t.add_argument("exp_dir")
    s = sub.add_parser("synth")
    s.add_argument("exp_dir")
    s.add_argument("data_dir")
    s.add_argument("out_dir")
    return parser


def cmd_train(args) -> int:

    config = load_dominance_config(args.config)
    data = Path(args.data_dir)
    config = replace(config, frame_rate=stream_frame_rate(data, config.frame_rate, args.config))
    utts, bad = load_training(data / "phones.ctm", data / "feats.scp", config.frame_rate)
    for b in bad:
        print(f"dominance: WARNING: skipped: {b}", file=sys.stderr)
    total = len(utts) + len(bad)
    if total == 0 or len(utts) < config.min_share * total:
        raise DominanceError(f"{data}: only {len(utts)} of {total} utterances usable (need {config.min_share:.0%})")
    exp = Path(args.exp_dir)
    exp.mkdir(parents=True, exist_ok=True)
    model, report = fit(utts, config, exp, progress=not args.no_progress)
    report["skipped"] = bad
    report["config"] = args.config
    report["data_dir"] = str(data)
    model.save(exp / "model.npz")
    write_json(report, exp / "fit.json")
    chain = np.load(exp / "posterior.npz")["chain"]
    draws = posterior_samples(chain, config.burn, len(model.classes), 400, config.seed)
    plot_posterior(draws, model.classes, exp / "posterior.png")
    with atomic_write(exp / "report.md") as f:
        f.write(render_report(report, model))
    d = report["diagnostics"]
    print(
        f"dominance: trained in {report['wall_seconds']:.0f} s ({report['cpu_seconds']:.0f} s of CPU): acceptance "
        f"{d['acceptance_mean']:.2f}, tau max {d['tau_max']:.0f} steps, {d['effective_samples_min']:.0f} effective "
        f"samples at least; training RMSE {report['train_rmse']:.3f}",
        flush=True,
    )
    return 0


def cmd_synth(args) -> int:
    exp, data, out = Path(args.exp_dir), Path(args.data_dir), Path(args.out_dir)
    model = DominanceModel.load(exp / "model.npz")
    phones = read_ctm(data / "phones.ctm")
    utts = [u for u, _ in read_table(data / "utt2spk")] if (data / "utt2spk").is_file() else sorted(phones)
    missing = [u for u in utts if u not in phones]
    if missing:
        raise DominanceError(f"{data}/phones.ctm: no phones for utterance(s) {' '.join(missing[:5])}")
    fallbacks = json.loads((exp / "fit.json").read_text()).get("fallbacks", {}) if (exp / "fit.json").is_file() else {}

    def items():
        for utt in utts:
            segs = phones[utt]
            used = {s.symbol for s in segs}
            for p, note in fallbacks.items():
                if p in used:
                    print(f"dominance: WARNING: utterance {utt}: {note}", file=sys.stderr)
            try:
                yield utt, model.synthesise(segs, int(round(segs[-1].end * model.frame_rate)), utt).astype(np.float32)
            except DominanceError as e:
                raise DominanceError(f"{data}/phones.ctm: {e}") from e

    out.mkdir(parents=True, exist_ok=True)
    scp = write_ark(out / "feats", items())
    write_frame_rate(out, model.frame_rate)
    print(f"dominance: synthesised {len(utts)} utterances -> {scp}", flush=True)
    return 0


def plot_posterior(draws: np.ndarray, classes: list[str], png: Path) -> None:
    """Posterior dominance functions D(tau) of a few classes: median and 90% band of the draws."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [c for c in PLOTTED if c in classes] or classes[:3]
    tau = np.linspace(-0.3, 0.3, 241)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for name in shown:
        g = classes.index(name)
        curves = np.stack([dominance_curve(tau, d[g]) for d in draws])
        lo, mid, hi = np.percentile(curves, [5, 50, 95], axis=0)
        (line,) = ax.plot(tau * 1000, mid, lw=1.6, label=name.replace("_", " "))
        ax.fill_between(tau * 1000, lo, hi, color=line.get_color(), alpha=0.25, lw=0)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_yscale("log")  # alphas span orders of magnitude
    ax.set_xlabel("time from the phone's centre (ms)")
    ax.set_ylabel("dominance D (alpha of silence = 1, log scale)")
    ax.set_title("Posterior dominance functions (median, 90% band)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def render_report(report: dict, model: DominanceModel) -> str:
    d = report["diagnostics"]
    lines = [
        "# Dominance model (stages 8-9): Cohen & Massaro 1993, dominance parameters sampled by emcee",
        "",
        *header_lines(),
        f"Targets per phone (all AAM coefficients), dominance alpha, theta before / after the centre and c per phone "
        f"class (`{report['config']}`). Trained on `{report['data_dir']}`: {report['utterances']} utterances "
        f"({len(report['skipped'])} skipped). The likelihood (targets and noise integrated out) is evaluated on "
        f"{len(report['fit_utterances'])} of them, {report['fit_frames']} frames (every 4th: 25 fps) and "
        f"{report['fit_pairs']} frame-phone pairs; the targets are then solved on every frame of every training "
        "utterance for the posterior median.",
        "",
        "## Sampler",
        "",
        "| walkers | steps | burn-in | acceptance fraction (mean, min-max) | autocorrelation time (mean, max; steps) "
        "| kept steps / max tau | effective samples (min) | chain long enough for tau (> 50 tau) |",
        "|---|---|---|---|---|---|---|---|",
        f"| {report['walkers']} | {report['steps']} | {report['burn']} | {d['acceptance_mean']:.3f} "
        f"({d['acceptance_min']:.3f}-{d['acceptance_max']:.3f}) | {d['tau_mean']:.1f}, {d['tau_max']:.1f} | "
        f"{d['steps_over_tau']:.1f} | {d['effective_samples_min']:.0f} | {'yes' if d['reliable'] else 'no'} |",
        "",
        f"Started from {START[report['laplace_start']]} "
        f"the MAP (log posterior {report['map_log_posterior']:.1f}). CPU time: MAP {report['map_cpu_seconds']:.1f} s, "
        f"Laplace {report.get('laplace_cpu_seconds', 0):.1f} s, sampling {report['sampling_cpu_seconds']:.1f} s; "
        f"the whole training {report['wall_seconds']:.0f} s wall, {report['cpu_seconds']:.0f} s CPU (one "
        "process; in a full run stage 8 trains it beside the networks, so wall time includes waiting). "
        f"Training RMSE (first 5 coefficients): {report['train_rmse']:.3f}.",
        "",
        "## Posterior (median and 5-95% interval)",
        "",
        "| class | phones | " + " | ".join(PARAMS) + " |",
        "|---|---|" + "---|" * len(PARAMS),
    ]
    for g, row in report["posterior"].items():
        cells = []
        for p in PARAMS:
            q = row[p]
            cells.append("1 (fixed)" if g == model.classes[0] and p == "alpha" else
                         f"{q['median']:.3g} [{q['p05']:.3g}, {q['p95']:.3g}]")
        lines.append(f"| {g} | {' '.join(row['phones'])} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "theta in s^-c; each phone takes its class's dominance. `posterior.png`: the posterior dominance functions "
        "of bilabials, rounded vowels, open vowels and lingual consonants.",
        "",
    ]
    if report["fallbacks"]:
        lines += ["## Phones without training data", ""] + [f"- {n}" for n in report["fallbacks"].values()] + [""]
    if report["skipped"]:
        lines += ["## Skipped utterances", ""] + [f"- {n}" for n in report["skipped"]] + [""]
    return "\n".join(lines)


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    return cmd_train(args) if args.command == "train" else cmd_synth(args)


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

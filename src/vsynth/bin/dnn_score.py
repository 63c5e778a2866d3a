"""Stage 10: score systems against the tracked reference and write the results.

  dnn_score <ref-feats.scp> <out-dir> <name>=<synth-feats.scp> ...
Writes <out>/<name>.json per system, <out>/RESULTS.md (tables shaped as the seed's Tables 3 and 5)
and, with --figure-utt and --phones-ctm, <out>/figure1.png: one coefficient over time, the reference
against the systems, with phone boundaries as vertical lines."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.dnn.score import system_scores
from vsynth.utils.fileio import atomic_write

SEED = {  # the seed's figures, correlation and RMSE (mean, std), for the tables' reference columns
    "A": (0.75, 0.07, 10.46, 2.17),
    "B": (0.75, 0.07, 10.43, 2.16),
    "C": (0.80, 0.07, 9.43, 2.24),
    "D": (0.81, 0.07, 9.39, 2.23),
    "E": (0.79, 0.07, 9.74, 2.26),
    "HSMM": (0.75, 0.08, 10.82, 2.13),
    "PH": (0.81, 0.07, 9.39, 2.23),
    "DV": (0.80, 0.06, 8.79, 1.25),
    "PHDV": (0.86, 0.05, 7.66, 1.28),
}


def _row(name, s):
    seed = SEED.get(name)
    ref = f"{seed[0]:.2f} ({seed[1]:.2f}) | {seed[2]:.2f} ({seed[3]:.2f})" if seed else "- | -"
    return (
        f"| {name} | {s['correlation']['mean']:.3f} ({s['correlation']['std']:.3f}) | {s['rmse']['mean']:.3f} "
        f"({s['rmse']['std']:.3f}) | {s['gv_ratio']['mean']:.2f} | {ref} |"
    )


def write_results(scores: dict, path: Path, num_utts: int) -> None:
    header = [
        "| system | correlation | RMSE | GV ratio | seed: correlation | seed: RMSE |",
        "|---|---|---|---|---|---|",
    ]
    lines = [
        "# Results",
        "",
        f"Test set: {num_utts} utterances. Correlation and RMSE between synthesised and tracked "
        "AAM coefficients, averaged over the first five coefficients, mean (std) over utterances. RMSE is in "
        "AAM-vector units (combined-model coefficients of this speaker's model), so it is not comparable in "
        "scale with the seed's; GV ratio is synthesis variance over reference variance.",
        "",
        "## Frame-level feature combinations (seed Table 3)",
        "",
    ] + header
    lines += [_row(n, scores[n]) for n in "ABCDE" if n in scores]
    lines += ["", "## Speech units (seed Table 5)", ""] + header
    lines += [_row(n, scores[n]) for n in ("PH", "DV", "PHDV") if n in scores]
    lines += ["| HSMM | not yet built (stage 8) | | | 0.75 (0.08) | 10.82 (2.13) |", ""]
    others = [n for n in scores if n not in "ABCDE" and n not in ("PH", "DV", "PHDV")]
    if others:
        lines += ["## Other systems", ""] + header + [_row(n, scores[n]) for n in others] + [""]
    with atomic_write(path) as f:
        f.write("\n".join(lines))


def figure1(refs, syns: dict, utt: str, phones, png: Path, coefficient: int = 4) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.5))
    r = refs[utt][:, coefficient]
    t = np.arange(len(r)) / 100.0
    ax.plot(t, r, "k", lw=2, label="reference (tracked)")
    for name, s in syns.items():
        ax.plot(t[: len(s[utt])], s[utt][: len(t), coefficient], lw=1.2, label=f"system {name}")
    for seg in phones:
        ax.axvline(seg.start, color="0.8", lw=0.6, zorder=0)
        ax.text((seg.start + seg.end) / 2, ax.get_ylim()[1], seg.symbol, ha="center", va="bottom", fontsize=6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"AAM coefficient {coefficient + 1}")
    ax.set_title(utt, fontsize=8, pad=12)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--figure-utt", help="utterance of the figure (default: the first)")
    parser.add_argument("--figure-systems", default="B,C", help="systems drawn in the figure")
    parser.add_argument("--phones-ctm", help="phone boundaries for the figure")
    parser.add_argument("ref_scp")
    parser.add_argument("out_dir")
    parser.add_argument("systems", nargs="+", help="name=feats.scp")
    return parser


def main(argv=None) -> int:
    import kaldiio

    args = get_parser().parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    refs = {k: np.asarray(v) for k, v in kaldiio.load_scp(args.ref_scp).items()}
    scores, syns = {}, {}
    for item in args.systems:
        name, _, scp = item.partition("=")
        syns[name] = {k: np.asarray(v) for k, v in kaldiio.load_scp(scp).items()}
        try:
            scores[name] = system_scores(refs, syns[name])
        except ValueError as e:
            print(f"dnn_score: ERROR: system {name} ({scp}): {e}", file=sys.stderr)
            return 1
        with atomic_write(out / f"{name}.json") as f:
            json.dump(scores[name], f, indent=1)
        s = scores[name]
        print(
            f"dnn_score: {name}: correlation {s['correlation']['mean']:.3f} ({s['correlation']['std']:.3f}), "
            f"RMSE {s['rmse']['mean']:.3f} ({s['rmse']['std']:.3f}), GV ratio {s['gv_ratio']['mean']:.2f}"
        )
    write_results(scores, out / "RESULTS.md", len(refs))
    if args.phones_ctm:
        from vsynth.data.ctm import read_ctm

        utt = args.figure_utt or sorted(refs)[0]
        shown = {n: syns[n] for n in args.figure_systems.split(",") if n in syns} or syns
        figure1(refs, shown, utt, read_ctm(args.phones_ctm)[utt], out / "figure1.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The results table (shaped as Tables 3 and 5 of Thangthai, Milner & Taylor, Interspeech 2016) and
that paper's Figure 1. Reports name the paper by its citation (``PAPER``); "seed" means a random seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_write

PAPER = "Thangthai et al. 2016"
PH_SYSTEM = "D"  # the paper's PH row of Table 5 is system D, every PH feature of Table 1
PAPER_SCORES = {  # the paper's figures, correlation and RMSE (mean, std), for the tables' reference columns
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


def _paper_ref(name: str) -> str:
    paper = PAPER_SCORES.get(name)
    return f"{paper[0]:.2f} ({paper[1]:.2f}) | {paper[2]:.2f} ({paper[3]:.2f})" if paper else "- | -"


def _row(name, s):
    ref = _paper_ref(name)
    return (
        f"| {name} | {s['correlation']['mean']:.3f} ({s['correlation']['std']:.3f}) | {s['rmse']['mean']:.3f} "
        f"({s['rmse']['std']:.3f}) | {s['gv_ratio']['mean']:.2f} | {ref} |"
    )


def write_results(scores: dict, path: Path, num_utts: int) -> None:
    header = [
        f"| system | correlation | RMSE | GV ratio | {PAPER}: correlation | {PAPER}: RMSE |",
        "|---|---|---|---|---|---|",
    ]
    lines = [
        "# Results",
        "",
        f"Test set: {num_utts} utterances. Correlation and RMSE between synthesised and tracked "
        "AAM coefficients, averaged over the first five coefficients, mean (std) over utterances. RMSE is in "
        "AAM-vector units (combined-model coefficients of this speaker's model), so it is not comparable in "
        f"scale with the figures of {PAPER}; GV ratio is synthesis variance over reference variance. The DV "
        "and PHDV systems read their DV labels off each test utterance's own video (oracle DVs), as in that "
        "paper's evaluation.",
        "",
        f"## Frame-level feature combinations ({PAPER}, Table 3)",
        "",
    ] + header
    lines += [_row(n, scores[n]) for n in "ABCDE" if n in scores]
    lines += ["", f"## Speech units ({PAPER}, Table 5)", ""] + header
    units = {"PH": scores.get("PH", scores.get(PH_SYSTEM)), "DV": scores.get("DV"), "PHDV": scores.get("PHDV")}
    lines += [_row(n, s) for n, s in units.items() if s is not None]
    lines += [f"| HSMM | not yet built (stage 8) | | | {_paper_ref('HSMM')} |", ""]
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

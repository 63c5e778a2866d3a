"""A viewing test's analysis, on whatever votes exist (rows as the store exports them). Every
mode reports its viewers' quality flags (vsynth.abtest.quality) and its results twice: without the
flagged viewers (the headline) and with every viewer.

The A/B mode:

- attention checks: a viewer passes one by choosing the real recording; viewers who failed any are
  left out of the analysis (and counted) unless told otherwise;
- for each pair of systems (A, B):
  - per-viewer majority wins, as in the seed: a viewer prefers A when they chose A in more of their
    pairs than B (equal counts are a tie), and the share of viewers preferring each system, with a
    two-sided binomial (sign) test of the viewers with a preference against 1/2;
  - the pooled preference: the votes for A among the votes for A or B ("no preference" votes are
    counted apart), a two-sided exact binomial test against 1/2 and the exact (Clopper-Pearson) 95%
    interval. Pooling treats votes as independent; the per-viewer test does not;
  - per-sentence preferences and the share of votes for the left side (a check on side bias).

The MOS mode (ACR with hidden reference, ITU-T P.910/P.913): per system and for the real recording
the MOS, and per system the DMOS (each rating minus the same viewer's rating of the hidden real
recording of the same sentence, plus 5), each with a 95% t-interval over viewers (each viewer's
mean is one observation, so a viewer's many ratings are not counted as independent), and the
DMOS difference of each pair of systems with its interval and a one-sample t-test.

The intelligibility mode: keyword accuracy (the letter and the digit: 0, 1/2 or 1 a trial) per
condition and SNR, and per system the share of the real face's benefit over audio alone that it
keeps, (system - audio) / (real - audio), per SNR and pooled; 95% intervals by a cluster bootstrap
over viewers (2000 resamples, seed 0).
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict

import numpy as np
from scipy.stats import binomtest
from scipy.stats import t as student

from vsynth.abtest import quality
from vsynth.corpus.info import header_lines

BOOTSTRAP = 2000


def binomial(k: int, n: int) -> dict:
    """k successes of n: share, two-sided exact binomial p against 1/2 and the exact 95% interval."""
    if n == 0:
        return {"k": 0, "n": 0, "share": None, "p": None, "ci95": [None, None]}
    t = binomtest(k, n, 0.5, alternative="two-sided")
    ci = t.proportion_ci(confidence_level=0.95, method="exact")
    return {"k": k, "n": n, "share": k / n, "p": float(t.pvalue), "ci95": [float(ci.low), float(ci.high)]}


def attention(rows: list[dict], reference: str = "reference") -> dict[str, dict]:
    """Per viewer: attention checks answered and passed."""
    out: dict[str, dict] = defaultdict(lambda: {"checks": 0, "passed": 0})
    for r in rows:
        if r["kind"] == "attention":
            v = out[str(r["viewer"])]
            v["checks"] += 1
            v["passed"] += int(r["chosen"] == reference)
    return dict(out)


def analyse(
    rows: list[dict],
    pairs: list[tuple[str, str]] | None = None,
    exclude_failed: bool = True,
    reference: str = "reference",
    mode: str = "ab",
    systems: list[str] | None = None,
    conditions: list[str] | None = None,
    snrs: list[float] | None = None,
) -> dict:
    """The results of a test's votes; ``exclude_failed`` leaves the flagged viewers out of the
    headline figures (``all_viewers`` keeps them)."""
    checks = attention(rows, reference) if mode != "mos" else _mos_checks(rows, reference)
    failed = sorted((v for v, c in checks.items() if c["passed"] < c["checks"]), key=_viewer_key)
    viewers = {str(r["viewer"]) for r in rows}
    flagged = quality.flags(rows, mode, reference)
    excluded = set(flagged) if exclude_failed else set()
    kept = [r for r in rows if str(r["viewer"]) not in excluded]

    def body(rs: list[dict]) -> dict:
        if mode == "mos":
            return _mos(rs, systems or sorted({r["chosen"] for r in rs} - {reference}), reference)
        if mode == "intelligibility":
            return _intelligibility(rs, systems or [], conditions or [], snrs or [], reference)
        tests = [r for r in rs if r["kind"] == "test"]
        ps = pairs
        if ps is None:
            ps = sorted({tuple(sorted((r["left_system"], r["right_system"]))) for r in tests})
        return {"pairs": [_pair(tests, a, b) for a, b in ps]}

    return {
        "mode": mode,
        "votes": len(rows),
        "viewers": len(viewers),
        "attention": {
            "viewers_checked": len(checks),
            "checks": sum(c["checks"] for c in checks.values()),
            "passed": sum(c["passed"] for c in checks.values()),
            "viewers_failed": failed,
            "excluded": bool(exclude_failed),
        },
        "quality": quality.summary(flagged, len(viewers)),
        "excluded": sorted(excluded, key=_viewer_key),
        **body(kept),
        "all_viewers": body(rows),
    }


def _mos_checks(rows: list[dict], reference: str) -> dict[str, dict]:
    out: dict[str, dict] = defaultdict(lambda: {"checks": 0, "passed": 0})
    for r in rows:
        if r["chosen"] == reference:
            v = out[str(r["viewer"])]
            v["checks"] += 1
            v["passed"] += int(not quality.failed_check(r, "mos", reference))
    return dict(out)


def t_interval(xs: list[float]) -> dict:
    """Mean and the 95% Student-t interval of independent observations (one per viewer)."""
    n = len(xs)
    if n == 0:
        return {"n": 0, "mean": None, "ci95": [None, None], "sd": None}
    m = float(np.mean(xs))
    if n == 1:
        return {"n": 1, "mean": m, "ci95": [None, None], "sd": None}
    sd = float(np.std(xs, ddof=1))
    half = float(student.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": m, "ci95": [m - half, m + half], "sd": sd}


def _ttest_p(xs: list[float]) -> float | None:
    n = len(xs)
    if n < 2:
        return None
    sd = float(np.std(xs, ddof=1))
    if sd == 0:
        return 0.0 if np.mean(xs) != 0 else 1.0
    tt = float(np.mean(xs)) / (sd / math.sqrt(n))
    return float(2 * student.sf(abs(tt), n - 1))


def _mos(rows: list[dict], systems: list[str], reference: str) -> dict:
    ratings: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))  # system -> viewer -> ratings
    by_sentence: dict[tuple[str, str], dict[str, int]] = defaultdict(dict)  # (viewer, utt) -> system -> rating
    for r in rows:
        if r["kind"] != "test":
            continue
        v, x = str(r["viewer"]), int(r["choice"])
        ratings[r["chosen"]][v].append(x)
        by_sentence[(v, r["utt"])][r["chosen"]] = x
    mos = {}
    for s in [*systems, reference]:
        per_viewer = [float(np.mean(x)) for x in ratings[s].values()]
        mos[s] = {**t_interval(per_viewer), "ratings": sum(len(x) for x in ratings[s].values())}
    dv: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for (v, _), got in by_sentence.items():
        if reference in got:
            for s in systems:
                if s in got:
                    dv[s][v].append(got[s] - got[reference] + 5)
    dmos = {s: t_interval([float(np.mean(x)) for x in dv[s].values()]) for s in systems}
    diffs = []
    for a, b in itertools.combinations(systems, 2):
        per_viewer = []
        for v in set(dv[a]) & set(dv[b]):
            per_viewer.append(float(np.mean(dv[a][v]) - np.mean(dv[b][v])))
        diffs.append({"a": a, "b": b, **t_interval(per_viewer), "p": _ttest_p(per_viewer)})
    return {"mos": mos, "dmos": dmos, "differences": diffs}


def _intelligibility(rows: list[dict], systems: list[str], conditions: list[str], snrs: list[float], reference: str):
    from vsynth.abtest.definition import AUDIO

    tests = [r for r in rows if r["kind"] == "test"]
    conditions = conditions or sorted({r["chosen"] for r in tests})
    snrs = [float(x) for x in snrs] or sorted({float(r["snr"]) for r in tests})
    viewers = sorted({str(r["viewer"]) for r in tests}, key=_viewer_key)
    cells = [(c, x) for c in conditions for x in snrs] + [(c, "all") for c in conditions]
    col = {cell: k for k, cell in enumerate(cells)}
    row = {v: k for k, v in enumerate(viewers)}
    sums = np.zeros((len(viewers), len(cells)))
    counts = np.zeros((len(viewers), len(cells)))
    for r in tests:
        i, acc = row[str(r["viewer"])], (r["correct"] or 0) / 2
        for cell in ((r["chosen"], float(r["snr"])), (r["chosen"], "all")):
            if cell in col:
                sums[i, col[cell]] += acc
                counts[i, col[cell]] += 1

    def accuracy(s, n):
        with np.errstate(invalid="ignore", divide="ignore"):
            return s.sum(axis=-2) / n.sum(axis=-2)

    point = accuracy(sums, counts)
    rng = np.random.default_rng(0)
    boot = None
    if len(viewers) >= 2:
        idx = rng.integers(0, len(viewers), (BOOTSTRAP, len(viewers)))
        boot = accuracy(sums[idx], counts[idx])  # (BOOTSTRAP, cells)

    def ci(values_point, values_boot):
        if values_boot is None or not np.isfinite(values_point):
            return [None, None]
        b = values_boot[np.isfinite(values_boot)]
        if len(b) < BOOTSTRAP // 2:
            return [None, None]
        return [float(np.percentile(b, 2.5)), float(np.percentile(b, 97.5))]

    acc = {}
    for c in conditions:
        acc[c] = {}
        for x in [*snrs, "all"]:
            k = col[(c, x)]
            p = float(point[k]) if np.isfinite(point[k]) else None
            acc[c][_snr_key(x)] = {
                "accuracy": p,
                "ci95": ci(point[k], None if boot is None else boot[:, k]),
                "trials": int(counts[:, k].sum()),
            }
    benefit = {}
    if reference in conditions and AUDIO in conditions:
        for s in systems:
            benefit[s] = {}
            for x in [*snrs, "all"]:
                ks, kr, ka = col[(s, x)], col[(reference, x)], col[(AUDIO, x)]

                def kept(a):
                    with np.errstate(invalid="ignore", divide="ignore"):
                        den = a[..., kr] - a[..., ka]
                        return np.where(den > 0, (a[..., ks] - a[..., ka]) / np.where(den > 0, den, 1), np.nan)

                p = float(kept(point))
                benefit[s][_snr_key(x)] = {
                    "kept": p if np.isfinite(p) else None,
                    "ci95": ci(p, None if boot is None else kept(boot)),
                }
    return {"accuracy": acc, "benefit": benefit, "snrs": snrs, "conditions": conditions}


def _snr_key(x) -> str:
    return x if isinstance(x, str) else format(float(x), "g")


def _viewer_key(v: str):
    return (0, int(v)) if v.isdigit() else (1, v)


def _pair(rows: list[dict], a: str, b: str) -> dict:
    votes = [r for r in rows if {r["left_system"], r["right_system"]} == {a, b}]
    per_viewer: dict[str, dict] = defaultdict(lambda: {a: 0, b: 0, "none": 0})
    per_sentence: dict[str, dict] = defaultdict(lambda: {a: 0, b: 0, "none": 0})
    left = 0
    for r in votes:
        key = r["chosen"] if r["chosen"] in (a, b) else "none"
        per_viewer[str(r["viewer"])][key] += 1
        per_sentence[r["utt"]][key] += 1
        left += r["choice"] == "left"
    majority = {}
    for v, c in per_viewer.items():
        majority[v] = a if c[a] > c[b] else b if c[b] > c[a] else "tie"
    n_a = sum(m == a for m in majority.values())
    n_b = sum(m == b for m in majority.values())
    n_tie = sum(m == "tie" for m in majority.values())
    k = sum(c[a] for c in per_viewer.values())
    n = k + sum(c[b] for c in per_viewer.values())
    decided = sum(r["choice"] in ("left", "right") for r in votes)
    return {
        "a": a,
        "b": b,
        "votes": len(votes),
        "no_preference": len(votes) - n,
        "viewers": {
            "n": len(per_viewer),
            a: n_a,
            b: n_b,
            "tie": n_tie,
            "share_a": n_a / len(per_viewer) if per_viewer else None,
            "share_b": n_b / len(per_viewer) if per_viewer else None,
            "test": binomial(n_a, n_a + n_b),
        },
        "pooled": binomial(k, n),
        "left_share": left / decided if decided else None,
        "per_viewer": {v: dict(per_viewer[v], majority=majority[v]) for v in sorted(per_viewer, key=_viewer_key)},
        "per_sentence": {u: dict(per_sentence[u]) for u in sorted(per_sentence)},
    }


def _fmt(x, spec=".3f") -> str:
    return "-" if x is None else format(x, spec)


def _p(x) -> str:
    return "-" if x is None else (f"{x:.2g}" if x < 0.001 else f"{x:.3f}")


def _ci(c) -> str:
    return "-" if c[0] is None else f"[{c[0]:.3f}, {c[1]:.3f}]"


def quality_lines(result: dict) -> list[str]:
    q = result["quality"]
    lines = [
        "",
        "## Viewers' quality flags",
        "",
        f"{q['flagged']} of {q['viewers']} viewers flagged"
        + (
            " and left out of the figures above the 'every viewer' rows"
            if result["excluded"]
            else " (kept in every figure: --keep-failed)"
            if q["flagged"]
            else ""
        )
        + ": "
        + ", ".join(f"{k} {n}" for k, n in q["counts"].items())
        + " (src/vsynth/abtest/quality.py: failed-check, too-fast, one-sided, burst = five or more viewers "
        "from one client within ten minutes).",
    ]
    return lines


def markdown(result: dict, title: str = "A/B test", texts: dict[str, str] | None = None) -> str:
    """The results as RESULTS.md-style tables; ``texts`` (utterance -> sentence) labels the sentences."""
    if result.get("mode") == "mos":
        return _markdown_mos(result, title)
    if result.get("mode") == "intelligibility":
        return _markdown_intelligibility(result, title)
    texts = texts or {}
    att = result["attention"]
    lines = [
        f"# {title}: results",
        "",
        *header_lines(),
        f"{result['votes']} votes from {result['viewers']} viewers.",
        "",
        "The videos compare lips only: every system is painted by the same AAM renderer over the same still "
        "speaker background, without the head motion and blinks that the recipe's other videos carry "
        "(steps/package_abtest.sh renders without --face-motion).",
    ]
    if att["checks"]:
        lines.append(
            f"Attention checks: {att['passed']} of {att['checks']} passed; {len(att['viewers_failed'])} viewer(s) "
            f"failed one{' and are left out below' if att['excluded'] and att['viewers_failed'] else ''}"
            f"{': ' + ', '.join(att['viewers_failed']) if att['viewers_failed'] else ''}."
        )
    lines += [
        "",
        "## Majority wins (the seed's measure)",
        "",
        "A viewer prefers the system they chose in more of their pairs; the p-value is a two-sided binomial "
        "test of the viewers with a preference against 1/2.",
        "",
        "| A | B | viewers | prefer A | prefer B | tie | share preferring A | p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in result["pairs"]:
        v = p["viewers"]
        lines.append(
            f"| {p['a']} | {p['b']} | {v['n']} | {v[p['a']]} | {v[p['b']]} | {v['tie']} | "
            f"{_fmt(v['share_a'], '.0%')} | {_p(v['test']['p'])} |"
        )
    lines += [
        "",
        "## Pooled preference",
        "",
        "The votes for A among the votes for A or B, with a two-sided exact binomial test against 1/2 and the "
        "exact (Clopper-Pearson) 95% interval; votes are pooled as if independent.",
        "",
        "| A | B | votes | for A | no preference | share for A | 95% CI | p | left chosen |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for p in result["pairs"]:
        q = p["pooled"]
        lines.append(
            f"| {p['a']} | {p['b']} | {q['n']} | {q['k']} | {p['no_preference']} | {_fmt(q['share'])} | "
            f"[{_fmt(q['ci95'][0])}, {_fmt(q['ci95'][1])}] | {_p(q['p'])} | {_fmt(p['left_share'])} |"
        )
    if "all_viewers" in result:
        lines += [
            "",
            "Every viewer, flagged ones included:",
            "",
            "| A | B | votes | for A | share for A | 95% CI | p |",
        ]
        lines.append("|---|---|---|---|---|---|---|")
        for p in result["all_viewers"]["pairs"]:
            q = p["pooled"]
            lines.append(
                f"| {p['a']} | {p['b']} | {q['n']} | {q['k']} | {_fmt(q['share'])} | {_ci(q['ci95'])} | {_p(q['p'])} |"
            )
        lines += quality_lines(result)
    for p in result["pairs"]:
        lines += [
            "",
            f"## Per sentence: {p['a']} vs {p['b']}",
            "",
            f"| sentence | text | {p['a']} | {p['b']} | no preference | share for {p['a']} |",
            "|---|---|---|---|---|---|",
        ]
        for utt, c in p["per_sentence"].items():
            n = c[p["a"]] + c[p["b"]]
            share = _fmt(c[p["a"]] / n if n else None)
            text = texts.get(utt, "").replace("|", "/")
            lines.append(f"| {utt} | {text} | {c[p['a']]} | {c[p['b']]} | {c['none']} | {share} |")
    return "\n".join(lines) + "\n"


def _head(result: dict, title: str) -> list[str]:
    return [
        f"# {title}: results",
        "",
        *header_lines(),
        f"{result['votes']} answers from {result['viewers']} viewers.",
        "",
    ]


def _markdown_mos(result: dict, title: str) -> str:
    lines = _head(result, title) + [
        "Absolute category rating with hidden reference (ITU-T P.910/P.913 ACR-HR): each video alone, rated "
        "5 Excellent to 1 Bad; the real recording is one of them, unannounced. DMOS: each rating minus the same "
        "viewer's rating of the real recording of that sentence, plus 5. Intervals: 95% Student-t over viewers "
        "(each viewer's mean one observation).",
        "",
        "| stimulus | viewers | ratings | MOS | 95% CI | DMOS | 95% CI |",
        "|---|---|---|---|---|---|---|",
    ]
    for s, m in result["mos"].items():
        d = result["dmos"].get(s)
        lines.append(
            f"| {s} | {m['n']} | {m['ratings']} | {_fmt(m['mean'], '.2f')} | {_ci(m['ci95'])} | "
            f"{_fmt(d['mean'], '.2f') if d else '-'} | {_ci(d['ci95']) if d else '-'} |"
        )
    if result["differences"]:
        lines += ["", "| A | B | viewers | DMOS A - B | 95% CI | p (t-test) |", "|---|---|---|---|---|---|"]
        for d in result["differences"]:
            lines.append(
                f"| {d['a']} | {d['b']} | {d['n']} | {_fmt(d['mean'], '+.2f')} | {_ci(d['ci95'])} | {_p(d['p'])} |"
            )
    lines += ["", "Every viewer, flagged ones included:", "", "| stimulus | MOS | 95% CI | DMOS |", "|---|---|---|---|"]
    for s, m in result["all_viewers"]["mos"].items():
        d = result["all_viewers"]["dmos"].get(s)
        lines.append(f"| {s} | {_fmt(m['mean'], '.2f')} | {_ci(m['ci95'])} | {_fmt(d['mean'], '.2f') if d else '-'} |")
    return "\n".join(lines + quality_lines(result)) + "\n"


def _markdown_intelligibility(result: dict, title: str) -> str:
    snrs = [_snr_key(x) for x in result["snrs"]]
    lines = _head(result, title) + [
        "Speech in noise under a face: viewers report GRID's letter and digit; keyword accuracy (0, 1/2 or 1 a "
        "trial) per condition and SNR (dB), 95% intervals by a cluster bootstrap over viewers.",
        "",
        "| condition | " + " | ".join(f"{x} dB" for x in snrs) + " | all |",
        "|---|" + "---|" * (len(snrs) + 1),
    ]
    for c, per in result["accuracy"].items():
        cells = [f"{_fmt(per[x]['accuracy'])} {_ci(per[x]['ci95'])} (n={per[x]['trials']})" for x in [*snrs, "all"]]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    if result["benefit"]:
        lines += [
            "",
            "The share of the real face's benefit over audio alone that a system keeps, "
            "(system - audio) / (real - audio):",
            "",
            "| system | " + " | ".join(f"{x} dB" for x in snrs) + " | all |",
            "|---|" + "---|" * (len(snrs) + 1),
        ]
        for s, per in result["benefit"].items():
            lines.append(
                f"| {s} | "
                + " | ".join(f"{_fmt(per[x]['kept'], '.2f')} {_ci(per[x]['ci95'])}" for x in [*snrs, "all"])
                + " |"
            )
    lines += ["", "Every viewer, flagged ones included (accuracy, all SNRs):", ""]
    for c, per in result["all_viewers"]["accuracy"].items():
        lines.append(f"- {c}: {_fmt(per['all']['accuracy'])} {_ci(per['all']['ci95'])}")
    return "\n".join(lines + quality_lines(result)) + "\n"


def plot(result: dict, path, title: str = "A/B test") -> None:
    """The figure of a test's results (the A/B mode: per-viewer preferences; MOS: the MOS and DMOS
    with their intervals; intelligibility: accuracy against SNR per condition)."""
    if result.get("mode") in ("mos", "intelligibility"):
        return _plot_other(result, path, title)
    _plot_ab(result, path, title)


def _plot_other(result: dict, path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    if result["mode"] == "mos":
        names = list(result["mos"])
        for k, (key, label) in enumerate((("mos", "MOS"), ("dmos", "DMOS"))):
            xs, ys, lo, hi = [], [], [], []
            for i, s in enumerate(names):
                m = result[key].get(s)
                if m and m["mean"] is not None:
                    xs.append(i + 0.2 * (k - 0.5))
                    ys.append(m["mean"])
                    lo.append(m["mean"] - (m["ci95"][0] if m["ci95"][0] is not None else m["mean"]))
                    hi.append((m["ci95"][1] if m["ci95"][1] is not None else m["mean"]) - m["mean"])
            ax.bar(xs, ys, width=0.2, yerr=[lo, hi], capsize=4, label=label)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names)
        ax.set_ylim(1, 5.5)
        ax.set_ylabel("rating (95% CI)")
    else:
        snrs = result["snrs"]
        for c, per in result["accuracy"].items():
            ys = [per[_snr_key(x)]["accuracy"] for x in snrs]
            lo = [
                (y - per[_snr_key(x)]["ci95"][0]) if y is not None and per[_snr_key(x)]["ci95"][0] is not None else 0
                for x, y in zip(snrs, ys)
            ]
            hi = [
                (per[_snr_key(x)]["ci95"][1] - y) if y is not None and per[_snr_key(x)]["ci95"][1] is not None else 0
                for x, y in zip(snrs, ys)
            ]
            ys = [np.nan if y is None else y for y in ys]
            ax.errorbar(snrs, ys, yerr=[lo, hi], marker="o", capsize=3, label=c)
        ax.set_xlabel("SNR (dB)")
        ax.set_ylabel("keyword accuracy (95% CI)")
        ax.set_ylim(0, 1)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def _plot_ab(result: dict, path, title: str = "A/B test") -> None:
    """Per pair: each viewer's share of votes for A (bars, sorted; the majority line at 1/2), and the
    pooled share with its 95% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = result["pairs"] or []
    fig, axes = plt.subplots(len(pairs) or 1, 1, figsize=(8, 3.2 * max(1, len(pairs))), squeeze=False)
    for ax, p in zip(axes[:, 0], pairs):
        a, b = p["a"], p["b"]
        shares = sorted((c[a] / (c[a] + c[b]) for c in p["per_viewer"].values() if c[a] + c[b]), reverse=True)
        x = range(1, len(shares) + 1)
        ax.bar(x, shares, color=["tab:blue" if s > 0.5 else "tab:orange" if s < 0.5 else "grey" for s in shares])
        ax.axhline(0.5, color="k", lw=0.8, ls=":")
        q = p["pooled"]
        if q["share"] is not None:
            ax.axhline(q["share"], color="tab:green", lw=1.5, label=f"pooled {q['share']:.2f}")
            ax.axhspan(q["ci95"][0], q["ci95"][1], color="tab:green", alpha=0.15, label="95% CI")
            ax.legend(loc="lower left", fontsize=8)
        v = p["viewers"]
        ax.set_title(f"{a} vs {b}: {v[a]} of {v['n']} viewers prefer {a} (majority wins)", fontsize=10)
        ax.set_xlim(0.4, len(shares) + 0.6)
        ax.set_xticks(list(x))
        ax.set_xlabel("viewer (sorted by their share)")
        ax.set_ylabel(f"share of votes for {a}")
        ax.set_ylim(0, 1)
    if not pairs:
        axes[0, 0].text(0.5, 0.5, "no votes yet", ha="center", va="center")
        axes[0, 0].set_axis_off()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)

"""The results table (shaped as Tables 3 and 5 of Thangthai, Milner & Taylor, Interspeech 2016) and
that paper's Figure 1. Reports name the paper by its citation (``PAPER``); "seed" means a random seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.systems import RECOGNITION, TIMINGS, System, recipe_systems
from vsynth.utils.fileio import atomic_write

PAPER = "Thangthai et al. 2016"
PAPER_SCORES = {  # the paper's figures, correlation and RMSE (mean, std), for the tables' reference columns
    "A": (0.75, 0.07, 10.46, 2.17),
    "B": (0.75, 0.07, 10.43, 2.16),
    "C": (0.80, 0.07, 9.43, 2.24),
    "D": (0.81, 0.07, 9.39, 2.23),
    "E": (0.79, 0.07, 9.74, 2.26),
    "HSMM": (0.75, 0.08, 10.82, 2.13),
    "DV": (0.80, 0.06, 8.79, 1.25),
    "PHDV": (0.86, 0.05, 7.66, 1.28),
}


COLUMNS = (
    "system",
    "DVs at test",
    "DNN trained on DVs",
    "correlation",
    "RMSE",
    "RMSE, means removed",
    "landmarks (px)",
    "landmarks (% IOD)",
    "GV ratio",
    f"{PAPER}: correlation",
    f"{PAPER}: RMSE",
)


def seed_systems() -> list[System]:
    """The recipe's table for the seed's feature systems and every recognition mode: what a score
    name means where no table of syntheses is given."""
    dnn = [(s, False) for s in "ABCDE"] + [("DV", True), ("PHDV", True)]
    return recipe_systems(dnn, "conf/dnn/default.yaml", "conf/hsmm.yaml", "conf/dominance.yaml", list(RECOGNITION))


def _paper_ref(name: str) -> str:
    paper = PAPER_SCORES.get(name)
    return f"{paper[0]:.2f} ({paper[1]:.2f}) | {paper[2]:.2f} ({paper[3]:.2f})" if paper else "- | -"


def _cell(s: dict, key: str, fmt: str = ".3f") -> str:
    if key not in s:
        return "-"
    return f"{s[key]['mean']:{fmt}} ({s[key]['std']:{fmt}})"


def _row(name: str, s: dict, system: System | None, shown: str, timing: bool = False) -> str:
    """A row of the results tables: ``shown`` as the system, its DV condition, scores and the seed's
    figures (only where the row is the seed's condition: aligned timings, no predicted DVs)."""
    if system is None:
        test, train, ref = "-", "-", _paper_ref(name)
    else:
        test, train = system.dvs_at_test, system.dvs_in_training
        seed = system.features if system.family == "dnn" else system.name
        ref = _paper_ref(seed) if test != "predicted" and not timing and system.is_seed_model else "- | -"
    if timing:
        shown = f"{shown} | {TIMINGS[system.timing]}"
    iod = _cell(s, "landmark_iod", ".2f")
    return (
        f"| {shown} | {test} | {train} | {_cell(s, 'correlation')} | {_cell(s, 'rmse')} | {_cell(s, 'rmse_centred')} | "
        f"{_cell(s, 'landmark_px', '.2f')} | {iod} | {s['gv_ratio']['mean']:.2f} | {ref} |"
    )


def _protocol(protocol: dict | None, num_utts: int) -> list[str]:
    p = dict(protocol or {})
    lines = ["## Protocol", ""]
    if p.get("corpus"):
        where = f" ({p['root']})" if p.get("root") else ""
        lines.append(f"- Corpus: {p['corpus']}, speaker {p.get('speaker', '?')}{where}.")
    if p.get("video"):
        v = p["video"]
        lines.append(
            f"- Video: {v['frame_rate']:g} fps, {v['width']}x{v['height']}; AAM features at "
            f"{p.get('feature_rate', 100):g} fps."
        )
    if p.get("split"):
        lines.append(f"- Split: {p['split']}.")
    if p.get("utterances"):
        u = p["utterances"]
        lines.append(
            f"- Utterances: {u.get('train', '?')} train, {u.get('dev', '?')} dev, {u.get('test', num_utts)} test."
        )
    else:
        lines.append(f"- Test utterances: {num_utts}.")
    if p.get("network"):
        lines.append(f"- Network: {p['network']}.")
    for line in p.get("sequence_models", []):
        lines.append(f"- Sequence model {line} (src/vsynth/dnn/seq.py; the same MLPG).")
    for line in p.get("acoustic_models", []):
        lines.append(f"- Acoustic model {line} (src/vsynth/acoustic; no phones: the sound itself).")
    if p.get("generation"):
        lines.append(f"- Parameter generation of the DNNs: {p['generation']}.")
    lines.append(
        "- Phone timings: " + p.get("phone_timings", "forced alignment of each test utterance's audio (stage 1)") + "."
    )
    lines.append(
        "- DVs: *predicted* from those phones by stage 5 (no video), unless a row says *oracle*: read off the "
        "test utterance's own video by stage 4, information a user animating a new sentence does not have. "
        "DNNs trained on *oracle* DVs saw stage 4's DVs of the training videos; *predicted (jackknife)* ones "
        "saw the training set's DVs as predicted by predictors that did not see those utterances."
    )
    lines.append(
        "- No row opens the test video or its AAM track to synthesise; the track is the reference it is scored against."
    )
    lines += [
        "- Scores over the test utterances, mean (std): correlation and RMSE between synthesised and tracked AAM "
        "coefficients, averaged over the first five, as in "
        f"{PAPER}; RMSE with each utterance's mean removed from both; the mean distance of the 34 landmarks "
        "decoded from the synthesised and the reference AAM shape, in pixels and in % of the inter-ocular distance "
        "(IOD" + (f" = {p['iod_px']:.1f} px, dlib on the training frames" if p.get("iod_px") else "") + "); "
        "GV ratio, synthesis variance over reference variance. RMSE is in AAM-vector units of this speaker's "
        f"model, not comparable in scale with the figures of {PAPER}; the landmark error is.",
        "",
    ]
    return lines


def _pct(x) -> str:
    return "-" if x is None or x != x else f"{100 * x:.1f}%"


def _audio_section(
    scores: dict, recognised: list[System], table: list[System], recognition: dict[str, dict]
) -> list[str]:
    """The rows of syntheses from recognised phones, each recognition mode beside the transcript's
    forced alignment (the same system's row on aligned timings)."""
    if not recognised:
        return []
    cols = (
        "system",
        "phones from",
        "WER",
        "PER",
        "phones matched",
        "boundary error (ms)",
        "within 40 ms",
        "phone loop used",
        "correlation",
        "RMSE",
        "landmarks (px)",
        "landmarks (% IOD)",
    )
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def visual(s):
        iod = _cell(s, "landmark_iod", ".2f")
        return f"{_cell(s, 'correlation')} | {_cell(s, 'rmse')} | {_cell(s, 'landmark_px', '.2f')} | {iod}"

    shown_twins = set()
    acoustic = [s for s in recognised if s.family == "acoustic"]
    recognised = [s for s in recognised if s.family != "acoustic"]
    if acoustic:  # the sound itself, beside the seed's PH network on the transcript's aligned phones
        ph = next((t for t in table if t.family == "dnn" and t.features == "D" and t.model == "dnn"
                   and t.timing == "aligned" and t.name in scores), None)
        if ph is not None:
            rows.append(f"| {ph.shown} | the transcript, forced-aligned (stage 1) |" + " - |" * 6
                        + f" {visual(scores[ph.name])} |")
        for s in acoustic:
            rows.append(f"| {s.shown} | none: the sound itself (acoustic model) |" + " - |" * 6
                        + f" {visual(scores[s.name])} |")
    for s in recognised:
        twin = s.aligned_twin(table)
        if s.dvs == "-":
            label = s.shown
        elif s.is_seed_model:
            label = twin.name if twin else s.name
        else:
            label = f"{s.shown}, DVs {s.dvs_at_test}"
        if twin is not None and twin.name in scores and twin.name not in shown_twins:
            shown_twins.add(twin.name)
            aligned = visual(scores[twin.name])
            rows.append(f"| {label} | the transcript, forced-aligned (stage 1) |" + " - |" * 6 + f" {aligned} |")
        r = recognition.get(s.recognition, {})
        b = r.get("boundaries", {})
        wer = "- (no words)" if r and r.get("wer") is None else _pct((r.get("wer") or {}).get("rate"))
        mad = f"{b['mean_abs_diff_ms']:.1f}" if b.get("mean_abs_diff_ms") == b.get("mean_abs_diff_ms") and b else "-"
        rows.append(
            f"| {label} | {RECOGNITION.get(s.recognition, s.recognition)} | {wer} | "
            f"{_pct((r.get('per') or {}).get('rate'))} | "
            f"{_pct(b.get('matched_share'))} | {mad} | {_pct(b.get('within_tolerance'))} | "
            f"{_pct(r.get('fallback_share'))} | {visual(scores[s.name])} |"
        )
    heard = ""
    if acoustic:
        heard = (
            " The acoustic rows recognise nothing: a sequence model maps each frame's log-mel filterbank straight "
            "to the AAM trajectory (src/vsynth/acoustic; trained on the speaker's recordings and augmented copies "
            "of them; the live one causal, with the look-ahead its name says), no phones, no transcript; they "
            "stand beside the seed's PH network on the transcript's aligned phones."
        )
    return (
        [
            "## From audio alone: no transcript, no video",
            "",
            "Each test recording's phones recognised by pocketsphinx (its bundled en-us acoustic model; stage 11), "
            "then the same synthesis as the rows above, next to the same network on the phones force-aligned to the "
            "transcript. Scored against the transcript: word error rate (WER; the phone loop's pseudo-words count as "
            "errors), phone error rate (PER), and phone boundary agreement: the recognised and the aligned phone "
            "sequences are matched by edit distance and the start and end of each phone found in both are compared "
            "(mean absolute difference, share within 40 ms; phones matched: the share of the aligned phones found). "
            "The synthesis keeps the recording's own time axis, so "
            "it is scored as it is. The GRID grammar and word list know the corpus' sentences; the general LM and "
            "the phone loop do not." + heard,
            "",
        ]
        + rows
        + [""]
    )


def _hsmm_notes(scores: dict) -> list[str]:
    """What the HSMM row is, and the RMSE of the PH+DV networks over the HSMM's."""
    if "HSMM" not in scores:
        return []
    out = [
        "HSMM: the baseline of stages 8-9, five-state hidden semi-Markov models of the full-context phone labels "
        "(no DVs), decision-tree clustered with MDL, with the state durations fitted to the same aligned phone "
        "timings as the networks and MLPG over the states' means and variances (exp/hsmm/report.md)."
    ]
    hr = scores["HSMM"]["rmse"]["mean"]
    paper = PAPER_SCORES["PHDV"][2] / PAPER_SCORES["HSMM"][2]
    ratios = [
        f"{label} {scores[n]['rmse']['mean'] / hr:.2f}"
        for n, label in (("PHDV_matched", "with predicted DVs"), ("PHDV_oracle", "with oracle DVs (oracle)"))
        if n in scores
    ]
    if ratios:
        out.append(
            f"RMSE of PHDV over the HSMM's: {', '.join(ratios)} ({PAPER}: {paper:.2f}, PHDV on DVs read off the video)."
        )
    h = scores["HSMM"].get("per_utterance", {})
    d = scores.get("PHDV_matched", {}).get("per_utterance", {})
    common = sorted(set(h) & set(d))
    if common:
        corr = sum(d[u]["correlation"] > h[u]["correlation"] for u in common)
        rmse = sum(d[u]["rmse"] < h[u]["rmse"] for u in common)
        out.append(
            f"Utterance by utterance, PHDV with predicted DVs beats the HSMM on {corr} of {len(common)} on "
            f"correlation and on {rmse} of {len(common)} on RMSE."
        )
    return [" ".join(out), ""]


def _dominance_notes(scores: dict) -> list[str]:
    """What the Dominance row is (not in the paper)."""
    if "Dominance" not in scores:
        return []
    return [
        "Dominance: the Cohen & Massaro (1993) coarticulation model of stages 8-9 (not in the paper): a target per "
        "phone and AAM coefficient, blended by dominance functions per phone class whose parameters emcee "
        "sampled (targets integrated out); the posterior median, on the same aligned phone timings "
        "(exp/dominance/report.md).",
        "",
    ]


def articulation_label(name: str, system: System | None) -> str:
    """How a system is named in the articulation table: its label, its DVs and phone timings said."""
    if name == "reference":
        return "reference (tracked)"
    if system is None:
        return name
    test, train = system.dvs_at_test, system.dvs_in_training
    parts = []
    if test != "-":
        trained = f", trained on {train}" if system.family == "dnn" and train != test else ""
        parts.append(f"DVs {test}{trained}")
    if system.timing == "recognised":
        parts.append(RECOGNITION.get(system.recognition, system.recognition))
    elif system.timing != "aligned":
        parts.append(TIMINGS[system.timing])
    return system.shown + (f" ({'; '.join(parts)})" if parts else "")


def _ratio(x, ref, fmt=".2f") -> str:
    return "-" if x is None or ref is None or not ref else f"{x / ref:{fmt}}"


def _viewer_section(scores: dict, articulation: dict | None, words: dict | None, by_name: dict) -> list[str]:
    """The table of what viewers see: each system's articulation as ratios to the reference's, its GV
    ratio, its DTW cost and the word classifier's accuracy on it, overall and per word class."""
    from vsynth.aam.articulation import PHONE_CLASSES

    if not articulation and not words:
        return []
    art = articulation or {}
    acc = (words or {}).get("systems", {})
    ref_art = art.get("reference", {})
    ref_acc = acc.get("reference")
    classes = list((ref_acc or {}).get("by_class", {}))
    head = ["system", *(f"{n}: aperture ratio" for n in PHONE_CLASSES), "bilabials closed: ratio (share)",
            "GV ratio", "DTW cost", "aperture correlation"]
    if ref_acc:
        head += ["word accuracy (ratio)", *classes]
    lines = [
        "## What viewers see: articulation against the reference, DTW cost, words read off the lips",
        "",
        "Each system's aperture/width at the phone centres of the table above as a ratio to the tracked "
        "reference's (1 opens or closes as the speaker does; under 1 at open vowels, over 1 at bilabials is "
        "under-articulation), its share of closed bilabials over the reference's, the GV ratio, and the cost of "
        "a dynamic time warp of its AAM parameters onto the reference's (Theobald & Matthews 2012: it predicts "
        "viewers' ratings better than RMSE or correlation; all coefficients, each utterance's mean removed, lower is "
        "better) and the correlation over time of its inner-lip aperture with the reference's (measured on the "
        "mouth, it compares builds whose AAMs differ, which the coefficients' correlation does not).",
    ]
    if ref_acc:
        c = words["classifier"]
        lines[-1] += (
            f" Word accuracy: a classifier trained on the real tracks of {c['train']} ({c['train_words']} words, "
            f"{c['vocabulary']} in its vocabulary; linear discriminant analysis, shrinkage {c['shrinkage']:g} chosen "
            f"on {c['dev']}) reads each test word off its trajectory (word boundaries from the alignment, utterance "
            "mean removed, duration normalised), on the real tracks (the ceiling, the reference row) and on each "
            "synthesis; the ratio is to the real tracks'. It is a proxy: a synthesis that lays each word's average "
            "gesture can read *better* than the speaker's own varied tokens."
        )
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in ["reference", *scores]:
        if name != "reference" and name not in art and name not in acc:
            continue
        label = articulation_label(name, by_name.get(name))
        a = art.get(name, {})
        cells = []
        for n in PHONE_CLASSES:
            mine, ref = a.get(n, {}), ref_art.get(n, {})
            cells.append(_ratio(mine.get("ratio"), ref.get("ratio")) if mine.get("count") and ref.get("count") else "-")
        b, rb = a.get("bilabials", {}), ref_art.get("bilabials", {})
        if b.get("count") and rb.get("count"):
            share = f"{100 * b['closed_share']:.0f}%"
            ratio = _ratio(b["closed_share"], rb["closed_share"])
            cells.append(f"{ratio} ({share})" if ratio != "-" else f"- ({share}; the reference closes none)")
        else:
            cells.append("-")
        s = scores.get(name, {})
        cells.append(f"{s['gv_ratio']['mean']:.2f}" if "gv_ratio" in s else "1.00" if name == "reference" else "-")
        cells.append(f"{s['dtw']['mean']:.1f}" if "dtw" in s else "0" if name == "reference" else "-")
        corr = s.get("aperture_correlation")
        cells.append(f"{corr['mean']:.3f}" if corr else "1" if name == "reference" else "-")
        if ref_acc:
            mine = acc.get(name)
            if mine:
                cells.append(f"{100 * mine['accuracy']:.1f}% ({_ratio(mine['accuracy'], ref_acc['accuracy'])})")
                per = mine.get("by_class", {})
                cells += [f"{100 * per[k]['accuracy']:.0f}%" if k in per else "-" for k in classes]
            else:
                cells += ["-"] * (1 + len(classes))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


def distinct_labels(table: list[System]) -> list[System]:
    """The table with every row the report would name like another of its kind (two configs of one
    sequence model class on the same inputs and timings) named by its config as well."""
    from collections import Counter

    def kind(s: System) -> tuple:
        return s.shown, s.dvs, s.timing, s.recognition

    seen = Counter(kind(s) for s in table)
    return [s.named_by_config() if seen[kind(s)] > 1 and not s.is_seed_model else s for s in table]


def write_results(
    scores: dict,
    path: Path,
    num_utts: int,
    protocol: dict | None = None,
    recognition: dict | None = None,
    articulation: dict | None = None,
    table: list[System] | None = None,
    words: dict | None = None,
    voices: dict | None = None,
    scored: str | None = None,
) -> None:
    """RESULTS.md of the scored systems (``scores``: name -> system_scores), each placed by its row of
    the table of syntheses (``table``; default: the seed's systems, seed_systems()): the seed's Table 5
    (synthesis without video, the baselines), text-only and audio-only syntheses beside their
    aligned-timing rows, Table 3, the oracle conditions, then any system the table does not place.
    ``scored``: the scored set's description where it is not the recipe's own test set (new clips
    scored with trained models), for the header to name."""
    table = distinct_labels(seed_systems() if table is None else table)
    by_name = {s.name: s for s in table}
    header = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines = ["# Results", "", *header_lines(scored=[scored] if scored else None)] + _protocol(protocol, num_utts)

    def scored(name_of_table: str) -> list[System]:
        return [s for s in table if name_of_table in s.in_tables and s.name in scores]

    units = [_row(s.name, scores[s.name], s, s.shown) for s in scored("units")]
    if not any(s.family == "hsmm" for s in scored("units")):  # the seed's baseline is always in its table
        units.append(f"| HSMM | - | - | not run (stages 8-9) | | | | | | {_paper_ref('HSMM')} |")
    if len(units) > 1 or "HSMM" in scores:
        lines += [f"## Speech units, synthesis without video ({PAPER}, Table 5)", ""] + header + units
        lines += [""] + _hsmm_notes(scores) + _dominance_notes(scores)
    text = []  # the aligned-timing rows again, each above its text-only rows
    shown_twins = set()
    for s in scored("text"):
        twin = s.aligned_twin(table)
        if twin is not None and twin.name in scores and twin.name not in shown_twins:
            shown_twins.add(twin.name)
            text.append(_row(twin.name, scores[twin.name], twin, twin.shown, True))
        text.append(_row(s.name, scores[s.name], s, s.shown, True))
    if text:
        timing_header = [
            "| " + " | ".join(COLUMNS[:1] + ("phone timings",) + COLUMNS[1:]) + " |",
            "|" + "---|" * (len(COLUMNS) + 1),
        ]
        lines += (
            [
                "## From text alone: phone timings predicted, no audio, no video",
                "",
                "Each sentence synthesised from its text (front end, letter to sound, duration model of "
                "stage 10), next to the same network on the aligned phone timings of the rows above. Its timing "
                "is its own, so it is laid onto the reference time axis before scoring: *warped through the phone "
                "boundaries* (piecewise linear through the predicted and the aligned boundaries, which leaves "
                "timing errors inside phones only) or *stretched end to end* (one linear stretch, which keeps "
                "every timing error). Both read the "
                "reference's alignment to lay the synthesis on its time axis, never to make it.",
                "",
            ]
            + timing_header
            + text
            + [""]
        )
    lines += _audio_section(scores, scored("audio"), table, recognition or {})
    if voices:
        from vsynth.acoustic.report import voices_section

        lines += voices_section(voices)
    table3 = [_row(s.name, scores[s.name], s, s.features) for s in scored("features")]
    if table3:
        lines += [f"## Frame-level feature combinations, no DVs, no video ({PAPER}, Table 3)", ""] + header + table3
        lines.append("")
    oracle = [_row(s.name, scores[s.name], s, s.label) for s in scored("oracle")]
    if oracle:
        lines += (
            [
                "## Oracle conditions (DVs read off each test utterance's own video; not available at synthesis time)",
                "",
                "DV-decode lays each oracle DV's centroid trajectory over its segment, with no DNN and no phones: what "
                "the oracle label itself carries of the reference it was read from.",
                "",
            ]
            + header
            + oracle
            + [""]
        )
    placed = {s.name for s in table if s.in_tables}
    others = [_row(n, scores[n], by_name.get(n), n) for n in sorted(scores) if n not in placed]
    if others:
        lines += ["## Other systems", ""] + header + others + [""]
    if articulation:
        from vsynth.aam.articulation import table_lines

        lines += [
            "## Articulation at phone centres",
            "",
            "How far the mouth opens and closes where viewers look first: the inner-lip aperture over the mouth "
            "width at the centre frame of each open vowel, rounded vowel and bilabial of the test set (phone "
            "timings as above), for the tracked reference and every system. A system that under-articulates opens "
            "less at open vowels and closes less at bilabials than the reference. The tracked reference itself "
            "against dlib on the video frames is in exp/aam/report/test/RESULTS.md.",
            "",
            *table_lines({articulation_label(n, by_name.get(n)): f for n, f in articulation.items()}, "system"),
            "",
        ]
    lines += _viewer_section(scores, articulation, words, by_name)
    with atomic_write(path) as f:
        f.write("\n".join(lines))


def figure1(refs, syns: dict, utt: str, phones, png: Path, rate: float, coefficient: int = 4) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.5))
    r = refs[utt][:, coefficient]
    t = np.arange(len(r)) / rate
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

"""The other-voices table of the acoustic models (vsynth.bin.acoustic_voices), for RESULTS.md."""

from __future__ import annotations

from vsynth.aam.articulation import PHONE_CLASSES

DESCRIBE = {
    "speaker": "the speaker (the test recordings)",
    "telephone": "the speaker at 8 kHz (telephone band)",
}


def describe(name: str) -> str:
    """How the table names a voice condition (vsynth.acoustic.voices.parse_conditions's names)."""
    from vsynth.acoustic.voices import parse_conditions

    if name in DESCRIBE:
        return DESCRIBE[name]
    try:
        c = next(c for c in parse_conditions(name) if c.name == name)
    except ValueError:
        return name
    if c.kind == "shift":
        return f"the speaker, pitch and formants x {c.factor:g} (FFmpeg)"
    return f"eSpeak NG {c.voice}" + (f", pitch {c.pitch}" if c.pitch != 50 else "")


def _cell(entry: dict, own: dict, cls: str) -> str:
    f, o = entry.get("articulation", {}).get(cls, {}), own.get("articulation", {}).get(cls, {})
    if not f.get("count"):
        return "-"
    ratio = f" ({f['ratio'] / o['ratio']:.2f})" if o.get("count") and o.get("ratio") else ""
    return f"{f['ratio']:.3f}{ratio}"


def voices_table(results: dict) -> list[str]:
    """Markdown: per model and condition, aperture/width at the phone centres of each class (in
    brackets its ratio to the same model on the speaker's own voice), the closed share of bilabials,
    the mouth-opening onsets against the aligned vowel starts, and the correlation with the tracked
    reference where the recording's time axis is kept."""
    classes = list(PHONE_CLASSES)
    head = ["model", "voice", *(f"{c}: aperture / width (ratio to the speaker's voice)" for c in classes),
            "bilabials closed", "opening onset: mean abs. (ms)", "signed (ms)", "vowels timed", "correlation",
            "phones"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    facts = results.get("facts", {})
    ref = results.get("reference", {})
    if ref:
        art = ref.get("articulation", {})
        o = ref.get("onsets", {})
        cells = [f"{art[c]['ratio']:.3f}" if art.get(c, {}).get("count") else "-" for c in classes]
        b = art.get("bilabials", {})
        lines.append(
            "| reference (tracked) | " + describe("speaker") + " | " + " | ".join(cells)
            + f" | {100 * b.get('closed_share', 0):.0f}% | {o.get('mean_abs_ms', float('nan')):.1f} | "
            f"{o.get('mean_signed_ms', float('nan')):+.1f} | {o.get('count', 0)} | 1 | aligned (stage 1) |"
        )
    for model, by_cond in results.get("models", {}).items():
        own = by_cond.get("speaker", {})
        for cond in results.get("conditions", []):
            e = by_cond.get(cond)
            if e is None:
                continue
            b = e.get("articulation", {}).get("bilabials", {})
            o = e.get("onsets", {})
            f = facts.get(cond, {})
            if cond.startswith("espeak-"):
                fb = f.get("fallback_events", 0)
                phones = "force-aligned" + (f" ({fb} of {f.get('sentences', 0)}: eSpeak's events)" if fb else "")
            else:
                phones = "the recording's (stage 1)"
            corr = f"{e['correlation']:.3f}" if "correlation" in e else "-"
            closed = f"{100 * b['closed_share']:.0f}%" if b.get("count") else "-"
            lines.append(
                f"| {model} | {describe(cond)} | " + " | ".join(_cell(e, own, c) for c in classes)
                + f" | {closed} | {o.get('mean_abs_ms', float('nan')):.1f} | "
                f"{o.get('mean_signed_ms', float('nan')):+.1f} | {o.get('count', 0)} | {corr} | {phones} |"
            )
    return lines


def voices_section(results: dict) -> list[str]:
    """RESULTS.md's section on the other voices."""
    return [
        "## The acoustic models on other voices",
        "",
        "No tracked face exists for another voice: each acoustic model's articulation at the phone centres "
        "(aperture over mouth width, as in the articulation table) in brackets as a ratio to the same model's on "
        "the speaker's own recordings of the same sentences (1: it articulates as it does for the speaker), and "
        "the timing of mouth opening: for each vowel after a consonant or a pause, when the inner-lip aperture "
        "passes half-way from its closure to its opening, against the vowel's start in the phones aligned to "
        "that audio (mean absolute and signed difference; negative: the mouth opens before the vowel's sound). "
        "The shifted recordings keep the test set's time axis and are also scored against the tracked "
        "reference. eSpeak NG reads the test transcripts. Stage 11, local/acoustic_voices.sh; "
        "src/vsynth/acoustic/voices.py.",
        "",
        *voices_table(results),
        "",
    ]

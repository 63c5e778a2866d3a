"""The length sweep (issue 39; vsynth.duration.sweep): sentences of 4 to 128 words from fixed word
lists, timed from their text alone by a trained duration model, against the speaker's own rate in a
forced alignment. Writes <out>/sweep.json (every sentence's figures), <out>/RESULTS.md (the table)
and <out>/sweep.png (words per minute and median phone duration by length, the speaker's median
and its +-15% band; with --compare, the curves of an earlier sweep.json too).

Conditions: the short-word list (GRID's syllables per word, so that words per minute compare), with
no punctuation (one phrase) and with a comma every 8 words; the long-word list with no punctuation
(scored by syllables per second and the per-phone ratio, which do not depend on word length)."""

import argparse
import json
import math
from pathlib import Path

from vsynth.corpus.info import header_lines
from vsynth.duration.model import load_duration_model
from vsynth.duration.sweep import LENGTHS, by_length, read_word_list, run_sweep, speaker_rate, sweep_sentences
from vsynth.text.frontend import Frontend, Lexicon
from vsynth.utils.fileio import atomic_write, write_json

TOLERANCE = 0.15  # the benchmark's goal: words per minute within 15% of the speaker's median


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--g2p", help="letter-to-sound model for words CMUdict lacks (stage 10's)")
    parser.add_argument("--words", default="tests/data/length_sweep_words.txt")
    parser.add_argument("--long-words", default="tests/data/length_sweep_long_words.txt")
    parser.add_argument("--lengths", default=",".join(map(str, LENGTHS)))
    parser.add_argument("--per-length", type=int, default=3, help="sentences of each length and condition")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--compare", action="append", default=[], help="name=<sweep.json> of another sweep, plotted")
    parser.add_argument("duration_dir", help="the duration model (exp/duration)")
    parser.add_argument("reference", help="a forced alignment with phones.ctm and words.ctm (exp/align/train)")
    parser.add_argument("out_dir")
    return parser


def conditions(args) -> dict[str, list[tuple[str, str]]]:
    lengths = [int(n) for n in args.lengths.split(",")]
    short, long_words = read_word_list(args.words), read_word_list(args.long_words)
    return {
        "short words, one phrase": sweep_sentences(short, lengths, args.per_length, args.seed),
        "short words, a comma every 8": sweep_sentences(short, lengths, args.per_length, args.seed, comma_every=8),
        "long words, one phrase": sweep_sentences(long_words, lengths, args.per_length, args.seed),
    }


def _fmt(x: float, spec: str) -> str:
    return "-" if x != x else format(x, spec)


def table(results: dict, speaker: dict) -> list[str]:
    wpm = speaker["wpm"]
    lines = [
        "| condition | words | wpm | wpm / speaker's | syllables/s | phone 10/50/90% (ms) | / per-phone means | "
        "median pause (ms) | length (s) | phones clipped |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| the speaker (forced alignment) | {speaker['words']:.0f} | {wpm:.0f} | 1.00 | "
        f"{speaker['syllables_per_s']:.2f} | {speaker['p10_phone_ms']:.0f} / {speaker['median_phone_ms']:.0f} / "
        f"{speaker['p90_phone_ms']:.0f} | - | {_fmt(speaker['median_pause_ms'], '.0f')} | - | - |",
    ]
    for name, per in results.items():
        for n, r in per.items():
            lines.append(
                f"| {name} | {n} | {r['wpm']:.0f} | {r['wpm'] / wpm:.2f} | {r['syllables_per_s']:.2f} | "
                f"{r['p10_phone_ms']:.0f} / {r['median_phone_ms']:.0f} / {r['p90_phone_ms']:.0f} | "
                f"{r['phone_mean_ratio']:.2f} | {_fmt(r['median_pause_ms'], '.0f')} | {r['total_s']:.1f} | "
                f"{r['clipped']:.0%} |"
            )
    return lines


def plot(path: Path, results: dict, speaker: dict, compare: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, ref, label in (
        (axes[0], "wpm", speaker["wpm"], "words per minute"),
        (axes[1], "median_phone_ms", speaker["median_phone_ms"], "median speech phone (ms)"),
    ):
        ax.axhline(ref, color="k", lw=1, label=f"speaker (forced alignment): {ref:.0f}")
        if key == "wpm":
            ax.axhspan(ref * (1 - TOLERANCE), ref * (1 + TOLERANCE), color="0.9", label="speaker +-15%")
        for name, per in results.items():
            if key == "wpm" and name.startswith("long"):
                continue  # its words are longer: words per minute do not compare
            ax.plot(list(per), [r[key] for r in per.values()], "o-", label=name)
        for name, per in compare.items():
            ax.plot(list(per), [r[key] for r in per.values()], "x--", label=f"{name} (short words, one phrase)")
        ax.set_xscale("log", base=2)
        lengths = sorted({n for per in results.values() for n in per})
        ax.set_xticks(lengths, [str(n) for n in lengths])
        if key == "median_phone_ms":
            ax.set_yscale("log")
        ax.set_xlabel("words in the sentence")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle("Speaking rate of typed sentences, timed by the duration model")
    fig.tight_layout()
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = load_duration_model(Path(args.duration_dir) / "duration.pt", out)
    ref = Path(args.reference)
    speaker = speaker_rate(ref / "phones.ctm", ref / "words.ctm")
    frontend = Frontend(Lexicon(args.g2p))
    rows = {name: run_sweep(frontend, model, sents) for name, sents in conditions(args).items()}
    results = {name: by_length(r) for name, r in rows.items()}
    compare = {}
    for item in args.compare:
        name, _, path = item.partition("=")
        earlier = json.loads(Path(path).read_text())["by_length"]
        compare[name] = {int(n): r for n, r in earlier["short words, one phrase"].items()}
    write_json({"speaker": speaker, "by_length": results, "sentences": rows}, out / "sweep.json")
    short = results["short words, one phrase"]
    worst = max(abs(r["wpm"] / speaker["wpm"] - 1) for r in short.values())
    lines = [
        "# The length sweep: the speaking rate of typed sentences of 4 to 128 words",
        "",
        *header_lines(),
        f"Duration model: {args.duration_dir}. Sentences: {args.per_length} a length and condition, words drawn "
        f"with seed {args.seed} from {args.words} (short, {args.long_words} long), timed from their text alone "
        "(the front end, stage 6's labels, the duration model: the code of `steps/time_text.sh`).",
        "",
        f"The speaker ({args.reference}, {speaker['utterances']} utterances of {speaker['words']:.0f} words): "
        f"{speaker['wpm']:.0f} words per minute (5-95%: {speaker['wpm_p5']:.0f}-{speaker['wpm_p95']:.0f}), "
        f"{speaker['syllables_per_s']:.2f} syllables/s, median speech phone {speaker['median_phone_ms']:.0f} ms, "
        f"median pause {_fmt(speaker['median_pause_ms'], '.0f')} ms ({speaker['utterances_with_pauses']} utterances "
        "with a pause).",
        "",
        "Rates are over each sentence's speech, first word's start to last word's end (pauses inside included). "
        "'/ per-phone means': the speech phones' total duration over the speaker's mean durations of the same phones "
        "(1: the speaker's average pace, whatever the words). 'phones clipped': the share of phones with an input "
        "outside the duration model's training range (clipped into it).",
        "",
        *table(results, speaker),
        "",
        f"Short words, one phrase: the furthest length is {worst:.0%} from the speaker's words per minute "
        f"(goal: within {TOLERANCE:.0%}).",
        "",
    ]
    with atomic_write(out / "RESULTS.md") as f:
        f.write("\n".join(lines))
    plot(out / "sweep.png", results, speaker, compare)
    print("\n".join(table(results, speaker)))
    print(f"length_sweep: furthest from the speaker's {speaker['wpm']:.0f} wpm: {worst:.0%} -> {out}/RESULTS.md")
    return 0 if math.isfinite(worst) else 1


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

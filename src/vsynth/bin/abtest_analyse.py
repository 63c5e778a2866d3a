"""Analyse the votes of a viewing test, whatever votes exist, with and without the viewers its
quality flags mark (failed checks, too fast, one-sided, bursts from one client):
- A/B: per-viewer majority wins (the seed's measure) and the share of viewers preferring each
  system, the pooled preference with a two-sided exact binomial test and its 95% interval,
  per-sentence preferences;
- MOS: MOS and DMOS per system with 95% intervals over viewers, DMOS differences;
- intelligibility: keyword accuracy per condition and SNR, the share of the real face's benefit
  each system keeps;
and a plot: <out>/{results.json,RESULTS.md,preference.png}, and with --csv the votes as CSV.

  abtest_analyse.py [--csv exp/abtest/votes.csv] exp/abtest/test.json exp/abtest/votes.sqlite exp/abtest/results
  abtest_analyse.py exp/abtest/test.json votes.csv exp/abtest/results   (an export)"""

import argparse
import sys
from pathlib import Path

from vsynth.abtest import analysis, definition
from vsynth.abtest.store import Store, read_csv, to_csv
from vsynth.utils.fileio import write_json, write_text


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--csv", help="also write the votes here as CSV")
    parser.add_argument(
        "--keep-failed", action="store_true", help="keep flagged viewers (failed checks, too fast, ...) in the headline"
    )
    parser.add_argument("definition", help="test.json")
    parser.add_argument("votes", help="the vote database (.sqlite) or a CSV export")
    parser.add_argument("out_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    d = definition.load(args.definition, verify=False)
    votes = Path(args.votes)
    if not votes.is_file():
        raise ValueError(f"{votes}: no votes yet (serve the test with vsynth.bin.abtest_serve)")
    if votes.suffix == ".csv":
        rows = read_csv(votes)
    else:
        rows = Store(votes, d).rows()
    if args.csv:
        write_text(args.csv, to_csv(rows))
    result = analysis.analyse(
        rows, d.pairs or None, not args.keep_failed, d.reference or "", d.mode, d.systems, d.conditions, d.snrs
    )
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(result, out / "results.json")
    write_text(out / "RESULTS.md", analysis.markdown(result, d.name, {x.utt: x.text for x in d.sentences}))
    analysis.plot(result, out / "preference.png", d.name)
    for s, m in result.get("dmos", {}).items():
        mean = "-" if m["mean"] is None else f"{m['mean']:.2f}"
        print(f"abtest_analyse: {s}: DMOS {mean} from {m['n']} viewers")
    for s, m in result.get("benefit", {}).items():
        kept = m["all"]["kept"]
        print(f"abtest_analyse: {s}: keeps {'-' if kept is None else f'{kept:.2f}'} of the real face's benefit")
    for p in result.get("pairs", []):
        v, q = p["viewers"], p["pooled"]
        share = (
            "-" if q["share"] is None else f"{q['share']:.3f} [{q['ci95'][0]:.3f}, {q['ci95'][1]:.3f}], p={q['p']:.3g}"
        )
        print(
            f"abtest_analyse: {p['a']} vs {p['b']}: {v[p['a']]} of {v['n']} viewers prefer {p['a']} "
            f"(majority wins); pooled share for {p['a']} {share}"
        )
    flagged = result["quality"]["flagged"]
    print(f"abtest_analyse: {len(rows)} votes ({flagged} flagged viewers) -> {out}/RESULTS.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

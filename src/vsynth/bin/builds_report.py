"""The noise of whole builds: each system's scores in each build (``<name>=<build dir>``: its
exp/results/<system>.json on test and exp/results/dev/<system>.json on dev, where scored), with
their mean, standard deviation and range over the builds; then each system's difference from
--against (default D, the seed's PH DNN) build by build, the paired comparison that a claim of one
system over another rests on (a rebuild moves every system of it together: each build's AAM is a
space of its own). Writes <out>/RESULTS.md and <out>/results.json (local/study_builds.sh)."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_write

METRICS = (
    ("correlation", "correlation", ".3f"),
    ("rmse", "RMSE", ".1f"),
    ("rmse_centred", "RMSE, means removed", ".1f"),
)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--systems", required=True, help="the systems, space-separated")
    parser.add_argument("--against", default="D", help="the system the paired differences are taken from")
    parser.add_argument("out_dir")
    parser.add_argument("builds", nargs="+", help="<name>=<build dir>")
    return parser


def scores_of(build: Path, system: str, split: str) -> dict | None:
    path = build / "exp/results" / ("dev" if split == "dev" else "") / f"{system}.json"
    if not path.is_file():
        return None
    s = json.loads(path.read_text())
    return {key: s[key]["mean"] for key, _, _ in METRICS if key in s}


def paired(results: dict, names: list[str], against: str) -> dict:
    """Per split and system (``against`` itself left out), its score minus ``against``'s in each build
    where both were scored."""
    diffs = {}
    for split, table in results.items():
        ref = table.get(against, {})
        for system, per in table.items():
            if system == against:
                continue
            d = {n: {k: per[n][k] - ref[n][k] for k in per[n] if k in ref[n]} for n in names if n in per and n in ref}
            if d:
                diffs.setdefault(split, {})[system] = d
    return diffs


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    builds = []
    for item in args.builds:
        name, _, d = item.partition("=")
        if not d or not Path(d, "exp/results").is_dir():
            print(f"builds_report: ERROR: {item}: expected <name>=<build dir> with exp/results", file=sys.stderr)
            return 1
        builds.append((name, Path(d)))
    systems = args.systems.split()
    results = {}
    for split in ("test", "dev"):
        for system in systems:
            per = {name: scores_of(d, system, split) for name, d in builds}
            per = {k: v for k, v in per.items() if v}
            if per:
                results.setdefault(split, {})[system] = per
    if "test" not in results:
        print("builds_report: ERROR: no build has test scores of these systems", file=sys.stderr)
        return 1
    names = [n for n, _ in builds]
    lines = [
        "# The noise of whole builds",
        "",
        f"The same code built {len(builds)} times with other upstream seeds (the AAM's frame sample and "
        "k-means, the DV k-means, the DV predictor; each network's own seed the same): "
        + ", ".join(f"{n} ({d})" for n, d in builds) + ". Per system, its mean score in each build, "
        "then the mean, standard deviation (over builds, ddof 1) and range. A rebuild moves the systems of a "
        "build together (its AAM, the space every system is scored in, is its own), so a claim that one system "
        "beats another rests on their paired differences, build by build (the last tables): it holds beyond a "
        "rebuild's noise where the difference has the same sign in every build.",
        "",
    ]
    for split, table in results.items():
        for key, title, fmt in METRICS:
            lines += [f"## {split}: {title}", "", "| system | " + " | ".join(names) + " | mean | std | range |",
                      "|---|" + "---|" * (len(names) + 3)]
            for system, per in table.items():
                v = np.array([per[n][key] for n in names if n in per and key in per[n]])
                if not len(v):
                    continue
                cells = [f"{per[n][key]:{fmt}}" if n in per and key in per[n] else "-" for n in names]
                std = f"{v.std(ddof=1):{fmt}}" if len(v) > 1 else "-"
                lines.append(f"| {system} | " + " | ".join(cells) + f" | {v.mean():{fmt}} | {std} | "
                             f"{v.max() - v.min():{fmt}} |")
            lines.append("")
    diffs = paired(results, names, args.against)
    for split, table in diffs.items():
        for key, title, fmt in METRICS:
            lines += [f"## {split}: {title}, paired difference from {args.against}", "",
                      "| system | " + " | ".join(names) + " | mean | std | min | max | same sign in every build |",
                      "|---|" + "---|" * (len(names) + 5)]
            for system, per in table.items():
                v = np.array([per[n][key] for n in names if n in per and key in per[n]])
                if len(v) < 2:
                    continue
                cells = [f"{per[n][key]:+{fmt}}" if n in per and key in per[n] else "-" for n in names]
                same = "yes" if (v > 0).all() or (v < 0).all() else "no"
                lines.append(f"| {system} | " + " | ".join(cells) + f" | {v.mean():+{fmt}} | {v.std(ddof=1):{fmt}} | "
                             f"{v.min():+{fmt}} | {v.max():+{fmt}} | {same} |")
            lines.append("")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "RESULTS.md") as f:
        f.write("\n".join(lines))
    with atomic_write(out / "results.json") as f:
        json.dump({"builds": {n: str(d) for n, d in builds}, "scores": results, "against": args.against,
                   "differences": diffs}, f, indent=1)
    first = lines.index("## test: correlation")
    print("\n".join(lines[first : first + 4 + len(results["test"])]))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

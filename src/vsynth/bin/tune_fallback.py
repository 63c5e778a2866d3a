"""Choose the lm mode's fallback threshold on a dev set: for each candidate minimum word posterior,
the recordings whose recognised words score below it take the phone loop's synthesis, the others
keep the word path's, and the visual correlation of the two is averaged. Reads the two recognitions
(recognition.tsv: the word path's posterior per recording) and the two syntheses' scores
(dnn_score JSONs with per-utterance correlations); writes a table and the best threshold."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--thresholds", default="0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.01")
    parser.add_argument("lm_recognition_tsv")
    parser.add_argument("lm_scores_json")
    parser.add_argument("allphone_scores_json")
    parser.add_argument("out_md")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    rows = [ln.split("\t") for ln in Path(args.lm_recognition_tsv).read_text().splitlines()[1:]]
    conf = {r[0]: float(r[3]) for r in rows}
    lm = json.loads(Path(args.lm_scores_json).read_text())["per_utterance"]
    ph = json.loads(Path(args.allphone_scores_json).read_text())["per_utterance"]
    utts = sorted(set(conf) & set(lm) & set(ph))
    if not utts:
        print("tune_fallback: ERROR: no recording is in both recognitions and both scores", file=sys.stderr)
        return 1
    lines = [
        "| min word posterior | share falling back | correlation |",
        "|---|---|---|",
    ]
    best = None
    for t in [float(x) for x in args.thresholds.split(",")]:
        fall = [u for u in utts if not conf[u] >= t]
        c = np.mean([(ph if u in fall else lm)[u]["correlation"] for u in utts])
        lines.append(f"| {t:.2f} | {100 * len(fall) / len(utts):.0f}% | {c:.3f} |")
        if best is None or c > best[1] + 1e-9:
            best = (t, c)
    lines += ["", f"Best: {best[0]:.2f} (correlation {best[1]:.3f}, {len(utts)} recordings)", ""]
    with atomic_write(args.out_md) as f:
        f.write("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

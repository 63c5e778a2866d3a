#!/usr/bin/env bash
# Benchmark (not a test; issue 39): the speaking rate of typed sentences of 4 to 128 words, timed
# from their text alone by a finished run's duration model (exp/duration), against the speaker's
# own rate in its forced alignment (exp/align/train). Sentences come from the committed word lists
# tests/data/length_sweep{,_long}_words.txt (not from the training corpus's grammar), 20 a length
# and condition; src/vsynth/bin/length_sweep.py says what is measured. Writes
# exp/bench/length_sweep/{RESULTS.md,sweep.json,sweep.png}; the goal: words per minute of the
# short-word sentences within 15% of the speaker's median at every length. About a minute.
#   tests/bench/length_sweep.sh [--compare <name>=<sweep.json>]...    (earlier sweeps, plotted beside)
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
for f in exp/duration/duration.pt exp/align/train/phones.ctm exp/align/train/words.ctm; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
g2p=()
[ -f exp/g2p/g2p.npz ] && g2p=(--g2p exp/g2p/g2p.npz)
python3 -m vsynth.bin.length_sweep "${g2p[@]}" --per-length 20 "$@" exp/duration exp/align/train exp/bench/length_sweep

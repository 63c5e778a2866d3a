#!/usr/bin/env bash
# Benchmark (not a test): stage 3's cost against the number of utterances and its --nj speed-up:
# steps/aam_track.sh on the first N utterances of data/train (default 100, 300 and 900 at most: all
# there are), at nj=1 and nj=2, each from nothing (a fresh exp dir) with a finished build's model.
# Prints seconds, frames/s and seconds per utterance per run, and checks that nj=1 and nj=2 give
# byte-identical feats.
#   tests/bench/track_scaling.sh [--sizes "100 300 900"] [--njs "1 2"]
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes="100 300 900"
njs="1 2"
. ./path.sh
. utils/parse_options.sh
[ -f exp/aam/model/aam.npz ] && [ -f data/train/video.scp ] || {
  echo "$0: expected exp/aam/model/aam.npz and data/train/video.scp (run ./run.sh to stage 3 first)" >&2; exit 1; }
work=$(mktemp -d exp/bench_track.XXXXXX)
trap 'rm -rf "$work"' EXIT
all=$(wc -l < data/train/video.scp)
echo "| utterances | nj | seconds | frames | frames/s | s per utterance |"
echo "|---|---|---|---|---|---|"
for n in $sizes; do
  [ "$n" -gt "$all" ] && n=$all
  head -n "$n" data/train/utt2spk | cut -d' ' -f1 > "$work/utts"
  for nj in $njs; do
    d=$work/data_${n}_$nj
    utils/subset_data_dir.sh --utt-list "$work/utts" data/train "$d" > /dev/null
    rm -f "$d/feats.scp"
    start=$EPOCHREALTIME
    steps/aam_track.sh --nj "$nj" "$d" exp/aam/model "$work/exp_${n}_$nj" > "$work/log_${n}_$nj" 2>&1 \
      || { cat "$work/log_${n}_$nj" >&2; exit 1; }
    end=$EPOCHREALTIME
    frames=$(python3 -c "import glob, numpy as np; print(sum(len(np.load(f)['error']) for f in glob.glob('$work/exp_${n}_$nj/job.*/utt/*.npz')))")
    python3 -c "import sys; n, nj, t, f = int(sys.argv[1]), sys.argv[2], float(sys.argv[4]) - float(sys.argv[3]), int(sys.argv[5]); print(f'| {n} | {nj} | {t:.1f} | {f} | {f / t:.0f} | {t / n:.3f} |')" \
      "$n" "$nj" "$start" "$end" "$frames"
  done
  first=${njs%% *}
  for nj in $njs; do
    python3 - "$work/data_${n}_$first/feats.scp" "$work/data_${n}_$nj/feats.scp" <<'PY' || exit 1
import sys

import kaldiio
import numpy as np

a, b = (kaldiio.load_scp(f) for f in sys.argv[1:])
same = sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)
if not same:
    sys.exit(f"track_scaling: {sys.argv[1]} and {sys.argv[2]} differ")
PY
  done
done
echo "feats of every nj: identical, utterance for utterance"

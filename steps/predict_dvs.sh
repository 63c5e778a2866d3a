#!/usr/bin/env bash
# Stage 5 (prediction): DVs of every utterance of a phone-only label dir with a trained DV
# predictor: <out>/dv.ctm (a DV CTM, like stage 4's, with the boundaries and identities the
# predictor chose) and <out>/bad. Reads the labels' phone tier only: no video, no AAM features.
set -euo pipefail

min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <label-dir> <predictor-exp-dir> <out-dir>"
  echo "e.g.: $0 exp/labels_ph/test exp/dvpred exp/dvpred/test"
  exit 1
fi
labels=$1
predictor=$2/predictor.pt
dir=$3
for f in "$labels/.done" "$predictor"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir"
inputs=("$labels/.done" "$predictor")
if up_to_date --options "$min_fraction" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir/dv.ctm is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dv_predict predict --min-fraction "$min_fraction" "$predictor" "$labels" "$dir" 2>&1 \
  | tee "$dir/log/predict.log"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$labels/labels.scp" "$dir/dv.ctm" "$dir/bad"
utils/mark_done.sh --per-utterance --options "$min_fraction" --output "$dir/dv.ctm" "$dir/.done" "${inputs[@]}"

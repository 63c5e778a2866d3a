#!/usr/bin/env bash
# DV labels of new data with a trained DV model (stage 4's, unchanged): <data-dir>/dv.ctm from its
# feats.scp (stage 3's tracks), for scoring a new set of clips or porting; the model and its
# stage's marker are not touched. The marker and log go in <exp-dir>.
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 <dv-exp-dir> <data-dir> <exp-dir>"
  echo "e.g.: $0 exp/dv data/new exp/dv_label/new"
  exit 1
fi
dv=$1
data=$2
dir=$3
for f in "$dv/dv_model.npz" "$dv/dv.yaml" "$dv/frame_rate" "$data/feats.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (the DV model of stage 4; the data dir's tracks of stage 3)" >&2; exit 1; }
done
inputs=("$dv/dv_model.npz" "$dv/dv.yaml" "$data/feats.scp")
. utils/lock.sh "$dir" "$data"
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $data/dv.ctm is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dv_learn --config "$dv/dv.yaml" --label-only --label "$data" -- none "$dv" \
  2>&1 | tee "$dir/log/dv_label.log"
utils/mark_done.sh --per-utterance --output "$data/dv.ctm" "$dir/.done" "${inputs[@]}"

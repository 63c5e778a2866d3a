#!/usr/bin/env bash
# DV-decode: the AAM trajectory of a DV CTM made of the DVs' centroid trajectories laid over their
# segments, with no DNN (src/vsynth/bin/dv_decode.py): <out>/feats.scp at the DVs' rate
# (<dv-exp-dir>/frame_rate).
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 <dv-exp-dir> <dv.ctm> <aam-model-dir> <out-dir>"
  echo "e.g.: $0 exp/dv data/test/dv.ctm exp/aam/model exp/dvdecode/test_oracle"
  exit 1
fi
dv=$1/dv_model.npz
ctm=$2
aam=$3/aam.json
dir=$4
for f in "$dv" "$ctm" "$aam"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir"
inputs=("$dv" "$ctm" "$aam")
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
dim=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["dim"])' "$aam")
python3 -m vsynth.bin.dv_decode --dim "$dim" "$dv" "$ctm" "$dir" 2>&1 | tee "$dir/log/dv_decode.log"
utils/mark_done.sh --per-utterance "$dir/.done" "${inputs[@]}"

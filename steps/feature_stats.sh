#!/usr/bin/env bash
# Stage 7, after the archives: normalisation statistics of the training dump (mean and standard
# deviation of the numerics and outputs) and the dense input dimension of every feature system.
# Writes <stats.npz> and <exp>/dims.json (+ dims.log).
set -euo pipefail

features_dir=conf/features

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <train-dump-dir> <dv-exp-dir> <stats.npz> <exp-dir>"
  echo "e.g.: $0 dump/train exp/dv dump/stats.npz exp/features"
  echo "Options: --features-dir <dir>   feature systems <dir>/<system>.yaml ($features_dir)"
  exit 1
fi
dump=$1
dv=$2/dv_model.npz
stats=$3
dir=$4
for f in "$dump/.done" "$dump/outputs.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
dv_model=none
[ -f "$dv" ] && dv_model=$dv
systems=("$features_dir"/*.yaml)
. utils/lock.sh "$dir"
inputs=("$dump/.done" "$dump/outputs.scp" "${systems[@]}")
[ "$dv_model" != none ] && inputs+=("$dv_model")
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $stats and $dir/dims.json are up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dump_features stats "$dump" "$stats"
python3 -m vsynth.bin.dump_features dims --frame-rate "$(cat "$dump/frame_rate")" "$dv_model" "$dir/dims.json" \
  "${systems[@]}" | tee "$dir/dims.log"
utils/mark_done.sh --output "$stats" --output "$dir/dims.json" "$dir/.done" "${inputs[@]}"

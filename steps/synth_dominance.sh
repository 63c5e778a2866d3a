#!/usr/bin/env bash
# Stage 9: synthesis with the dominance model from a set's phone timings alone (no AAM features or
# video are read): <out>/feats.scp, static AAM trajectories at the model's frame rate.
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 <dominance-exp-dir> <data-dir> <out-dir>"
  echo "e.g.: $0 exp/dominance data/test exp/dominance/synth/test"
  exit 1
fi
dir=$1
data=$2
out=$3
for f in "$dir/.done" "$dir/model.npz" "$data/phones.ctm"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$out"
inputs=("$dir/.done" "$dir/model.npz" "$data/phones.ctm")
if up_to_date "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.dominance synth "$dir" "$data" "$out" 2>&1 | tee "$out/log/synth.log"
utils/mark_done.sh --per-utterance --output "$out/feats.scp" "$out/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 9: synthesis with the HSMM baseline from a set's labels alone (no AAM features are read):
# <out>/feats.scp, static AAM trajectories at the labels' frame rate, and <out>/durations.txt.
# --timing labels keeps the labels' phone timings (state durations fitted to each phone, as HTS does
# with label times); --timing model takes the duration tree's.
set -euo pipefail

timing=labels
gv=config   # true | false | config (the model's conf/hsmm.yaml setting)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <hsmm-exp-dir> <label-dir> <out-dir>"
  echo "e.g.: $0 exp/hsmm exp/labels_ph/test exp/hsmm/synth/test"
  echo "Options: --timing labels|model --gv true|false|config"
  exit 1
fi
dir=$1
labels=$2
out=$3
for f in "$dir/.done" "$dir/model.npz" "$labels/.done"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$out"
inputs=("$dir/.done" "$dir/model.npz" "$labels/.done")
if up_to_date --options "$timing $gv" "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.hsmm synth --timing "$timing" --gv "$gv" "$dir" "$labels" "$out" 2>&1 | tee "$out/log/synth.log"
utils/mark_done.sh --per-utterance --options "$timing $gv" --output "$out/feats.scp" "$out/.done" "${inputs[@]}"

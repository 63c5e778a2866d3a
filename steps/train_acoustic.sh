#!/usr/bin/env bash
# Stage 8 for an acoustic model: train the sequence model of an acoustic config (conf/acoustic/*.yaml)
# on <dump>/train (the clean recordings and their augmented copies) against the AAM trajectories,
# early stopping on <dump>/dev (vsynth.bin.acoustic_train). Writes <exp>/{best.pt,stats.npz,
# acoustic.json,history.json,curve.png,log/train.log}. A trained model is skipped; --resume true
# (default) continues a killed run from its last epoch.
set -euo pipefail

resume=true

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [--resume true|false] <acoustic-config> <dump-dir> <exp-dir>"
  echo "e.g.: $0 conf/acoustic/blstm.yaml dump_acoustic/1a2b3c4d exp/acoustic_blstm"
  exit 1
fi
config=$1
dump=$2
dir=$3
for f in "$config" "$dump/train/feats.scp" "$dump/train/targets.scp" "$dump/dev/feats.scp" "$dump/dev/targets.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (stage 7 dumps it: steps/dump_acoustic.sh)" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate acoustic --files "$config")
mapfile -t config_files <<< "$files"
. utils/lock.sh "$dir"
inputs=("${config_files[@]}")
for x in train dev; do inputs+=("$dump/$x/feats.scp" "$dump/$x/targets.scp"); done
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is trained; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/config.yaml" < <(python3 -m vsynth.bin.show_config --validate acoustic "$config")
python3 -m vsynth.bin.acoustic_train --config "$config" --resume "$resume" "$dump" "$dir" > "$dir/log/train.log" 2>&1 \
  || { tail -n 20 "$dir/log/train.log" >&2; exit 1; }
grep -E "^acoustic_train:" "$dir/log/train.log" | tail -n 1
utils/mark_done.sh --output "$dir/best.pt" --output "$dir/stats.npz" --output "$dir/acoustic.json" \
  "$dir/.done" "${inputs[@]}"

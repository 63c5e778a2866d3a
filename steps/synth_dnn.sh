#!/usr/bin/env bash
# Stage 9: synthesis of a dumped set with a trained system (forward pass + MLPG):
# <exp>/synth/<name>/feats.scp (name: the set's, or --name), static AAM trajectories at the dump's frame rate (and its frame_rate beside them).
# Reads the dump's inputs only; dimensions and normalisation come from the trained system, and so does
# its closure filter (<exp>/closures.npz, where its config names one): applied after MLPG.
set -euo pipefail

features_dir=conf/features
name=              # output name under <exp>/synth (default: <set>)
out_dir=           # write here instead of <exp>/synth/<name>
require_dvs=false  # true: fail unless the system has DV inputs (synthesis from predicted DVs)
gv=false           # true: MLPG with global variance (Toda & Tokuda 2007; the training set's GV statistics)
gv_weight=1        # weight of the GV term (HTS's default)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <dnn-exp-dir> <dump-dir> <set> <dv-exp-dir>"
  echo "e.g.: $0 exp/dnn_PHDV dump test exp/dv"
  echo "Options: --name <synth-name> --out-dir <dir> --require-dvs true|false --features-dir <dir>"
  echo "         --gv true|false --gv-weight <w>   MLPG with global variance (default false)"
  exit 1
fi
dir=$1
dump=$2
set_name=$3
dv=$4/dv_model.npz
for f in "$dir/best.pt" "$dir/input.json" "$dump/$set_name/ids.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
dv_model=none
[ -f "$dv" ] && dv_model=$dv
out=${out_dir:-$dir/synth/${name:-$set_name}}
. utils/lock.sh "$out"
# What the synthesis reads: the model, its statistics and inputs, the DV model, the test inputs.
inputs=("$dir/best.pt" "$dir/input.json" "$dump/$set_name/ids.scp" "$dump/$set_name/numerics.scp")
[ -f "$dir/stats.npz" ] && inputs+=("$dir/stats.npz")
[ -f "$dir/closures.npz" ] && inputs+=("$dir/closures.npz")   # the system's closure filter (steps/train_dnn.sh)
[ "$dv_model" != none ] && inputs+=("$dv_model")
opts=$require_dvs   # what else the output depends on (as before GV existed, where it is off)
[ "$gv" = true ] && opts="$opts gv=$gv_weight"
if up_to_date --options "$opts" "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
extra=()
[ "$require_dvs" = true ] && extra+=(--require-dvs)
[ "$gv" = true ] && extra+=(--gv --gv-weight "$gv_weight")
[ -f "$dir/closures.npz" ] && extra+=(--closures "$dir/closures.npz")
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.dnn_synth --features-dir "$features_dir" "${extra[@]}" "$dir" "$dump" "$set_name" "$dv_model" \
  "$out" 2>&1 | tee "$out/log/synth.log"
utils/mark_done.sh --per-utterance --options "$opts" --output "$out/feats.scp" "$out/.done" "${inputs[@]}"

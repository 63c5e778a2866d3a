#!/usr/bin/env bash
# Stage 12: choose the system that local/animate.sh and local/lipsync.sh use by default, on the dev
# set, never on test: every no-video network of the table of syntheses (a DNN-family row on aligned
# timings whose DVs are none or predicted in training and at test: the seed's PH, the matched DV
# systems, every sequence model) synthesises the dev set from its dumped inputs (<dump>/dev, or
# <dump-predicted>/dev for predicted DVs), is scored against the dev set's tracks
# (<out>/<name>.json, <out>/RESULTS.md), and the one of the highest mean correlation is written to
# <default> (one line: its name; exp/dnn_<name> is its model).
set -euo pipefail

dump=dump
dump_predicted=dump_dvpred
dv_dir=exp/dv
default=exp/default_system
gv=false
gv_weight=1

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <systems.tsv> <dev-data-dir> <out-dir>"
  echo "e.g.: $0 exp/systems.tsv data/dev exp/results/dev"
  echo "Options: --dump <dir> --dump-predicted <dir> --dv-dir <dir> --default <file> --gv true|false --gv-weight <w>"
  exit 1
fi
table=$1
data=$2
out=$3
x=$(basename "$data")
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }
[ -f "$data/feats.scp" ] || { echo "$0: expected file $data/feats.scp to exist (the dev set's tracks)" >&2; exit 1; }

listed=$(python3 -m vsynth.bin.systems select --family dnn --timing aligned --dvs "- matched" \
  --columns name,dvs,model_dir "$table")
mapfile -t rows <<< "$listed"
[ -n "${rows[0]}" ] || { echo "$0: $table has no no-video network to choose from" >&2; exit 1; }
items=() names=()
declare -A model_of
for row in "${rows[@]}"; do
  IFS=$'\t' read -r name dvs model <<< "$row"
  [ -f "$model/.done" ] || { echo "$0: $name: $model is not trained (stage 8); left out"; continue; }
  d=$dump require=false
  [ "$dvs" = matched ] && d=$dump_predicted require=true
  steps/synth_dnn.sh --gv "$gv" --gv-weight "$gv_weight" --require-dvs "$require" --name "$x" "$model" "$d" "$x" \
    "$dv_dir" | grep -v "^steps/synth_dnn.sh " || true
  [ -f "$model/synth/$x/.done" ] || { echo "$0: $name: the synthesis of $x failed" >&2; exit 1; }
  items+=("$name=$model/synth/$x/feats.scp")
  model_of[$name]=$model
  names+=("$name")
done
[ "${#items[@]}" -gt 0 ] || { echo "$0: no trained no-video network in $table" >&2; exit 1; }
steps/score.sh --systems "$table" "$data" "$out" "${items[@]}" | grep "^score:\|nothing to do" || true
best=$(python3 -m vsynth.bin.best_system "$out" "${names[@]}")
model=${model_of[$best]}
[[ "$model" == */dnn_* ]] || { echo "$0: $best: its model dir $model is not <exp>/dnn_<name>" >&2; exit 1; }
echo "${model##*/dnn_}" | utils/atomic_write.sh "$default"
echo "$0: on $x, of ${names[*]}: $best ($model) has the highest correlation; local/animate.sh and local/lipsync.sh use it ($default)"

#!/usr/bin/env bash
# Stage 13 of run.sh, beside the best system's videos: the baselines' test videos (the HSMM, the
# dominance model: the same renderer over the speaker background, beside the real video, in
# <model_dir>/video) and animation curves (steps/export_curves.sh: CSV, JSON and Rhubarb-style
# mouth shapes at --fps) of --curve-systems; the first of them defines the mouth shapes the others use.
set -euo pipefail

nj=2
curve_fps=30                               # frame rate of the exported curves (24, 25, 30, 60...)
face_motion=                               # the speaker's head motion and blinks laid over the videos
curve_systems="Dominance PHDV_matched"     # systems whose test syntheses are exported as curves

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 5 ]; then
  echo "Usage: $0 [options] <systems.tsv> <test-data-dir> <train-data-dir> <aam-model-dir> <curves-dir>"
  echo "e.g.: $0 exp/systems.tsv data/test data/train exp/aam/model exp/curves"
  echo "Options: --nj <n> --curve-fps <n> --curve-systems <names> --face-motion <json>"
  exit 1
fi
table=$1
test_data=$2
train_data=$3
model=$4
curves=$5
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }

for family in hsmm dominance; do
  listed=$(python3 -m vsynth.bin.systems select --family "$family" --done true --columns label,model_dir,synth_dir "$table")
  mapfile -t rows <<< "$listed"   # read first: the renderer must not read the rows as its input
  for row in "${rows[@]}"; do
    [ -n "$row" ] || continue
    IFS=$'\t' read -r label dir out <<< "$row"
    steps/render.sh --nj "$nj" --caption "$label (no video)" --side-by-side true --face-motion "$face_motion" \
      "$test_data" "$out/feats.scp" "$model" "$dir/video"
  done
done
ref=()
[ -f "$test_data/feats.scp" ] && ref=(--reference-scp "$test_data/feats.scp" --plot-utt "$(head -n 1 "$test_data/utt2spk" | cut -d' ' -f1)")
shapes=()
listed=$(python3 -m vsynth.bin.systems select --names "$curve_systems" --skip-unknown --done true --scp "$table")
mapfile -t rows <<< "$listed"
for row in "${rows[@]}"; do
  [ -n "$row" ] || continue
  name=${row%%=*}
  steps/export_curves.sh --fps "$curve_fps" --name "$name" "${ref[@]}" "${shapes[@]}" "${row#*=}" "$train_data" \
    "$model" "$curves/$name"
  [ "${#shapes[@]}" -gt 0 ] || shapes=(--shapes "$curves/$name/mouth_shapes.json")
done

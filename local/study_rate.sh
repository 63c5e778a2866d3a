#!/usr/bin/env bash
# The frame-rate study of issue 14 (the seed's section 3: "preliminary tests examined visual frame
# rates of between 30 fps and 200 fps and established highest accuracy was with 100 fps"): the
# PH system modelled at --rates fps. Each rate's AAM streams are the build's tracked streams
# resampled to it (cubic spline, as stage 3 resamples the video-rate tracks), its inputs dumped from
# the build's phone-only labels at that rate (every window and length in ms: the same 160 ms window
# is K = 9 frames at 25 fps and 65 at 200), and its network trained afresh with the same DNN config
# and seed. Each synthesis is resampled back to the build's rate and scored against the build's
# reference there, frame for frame, so that every rate is measured on the same frames. Choose on
# dev; test is reported beside it. Writes exp/studies/rate/{RESULTS.md,rate.png,results.json}.
#   local/study_rate.sh [--nj 2] [--rates "25 50 100 200"] [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
rates="25 50 100 200"
system=D
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/rate
. ./cmd.sh
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

for f in data/{train,dev,test}/feats.scp exp/labels_ph/{train,dev,test}/.done "conf/features/$system.yaml" "$dnn_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
mkdir -p "$dir/log"
ref_rate=$(cat data/train/frame_rate)
nodv=$dir/no_dvs  # no DV model: the system is phones only
mkdir -p "$nodv"
# Per rate: the streams, the dumps and the statistics (sequential, each a few seconds to a minute).
: > "$dir/networks.list"
for r in $rates; do
  w=$dir/r$r
  for x in train dev test; do
    utils/copy_data_dir.sh "data/$x" "$w/data/$x"  # its stream: resampled below
    if ! up_to_date --options "$r" "$w/data/$x/.done" "data/$x/feats.scp"; then
      python3 -m vsynth.bin.resample_feats --rate "$r" "data/$x/feats.scp" "$w/data/$x" > "$w/data/$x/resample.log"
      utils/atomic_write.sh "$w/data/$x/feat_dim" < "data/$x/feat_dim"
      utils/mark_done.sh --options "$r" --output "$w/data/$x/feats.scp" "$w/data/$x/.done" "data/$x/feats.scp"
    fi
    outputs=true
    [ "$x" = test ] && outputs=false  # the test set's inputs only, its frames from the labels, as stage 7
    steps/dump_features.sh --outputs "$outputs" --frame-rate "$r" "$w/data/$x" "exp/labels_ph/$x" "$nodv" \
      "$w/dump/$x" > "$w/dump_$x.log"
  done
  steps/feature_stats.sh "$w/dump/train" "$nodv" "$w/dump/stats.npz" "$w/features" > "$w/stats.log"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$system" "$w/dump" conf/features "$nodv" "$w/dnn_$system" "${system}_r$r" "$r" >> "$dir/networks.list"
done
echo "$0: $(wc -l < "$dir/networks.list") networks ($system at $rates fps) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --resample true --report rate --frame-rate "$ref_rate" "$dir/networks.list" \
  "$dnn_conf" "$dir"

#!/usr/bin/env bash
# The amount-of-data study of issue 14 (its goal of a PH correlation of 0.85): the PH system trained
# afresh on nested, seeded subsets of the training set (--shares of its utterances; each share's
# utterances include the smaller shares'), with its own normalisation statistics, the same DNN
# config and seed, and scored on dev and on test. The seed trained on KB-2k, about 14 hours of one
# speaker (2543 sentences); GRID s1's training set is under 40 minutes, so the curve says how far
# more of the same speaker would carry. Choose on dev; test is reported beside it. Writes
# exp/studies/data/{RESULTS.md,data.png,results.json}.
#   local/study_data.sh [--nj 2] [--shares "0.125 0.25 0.5 1"] [--systems D] [--seed 0]
#                       [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
shares="0.125 0.25 0.5 1"
systems=D
seed=0
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/data
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in dump/stats.npz dump/{train,dev}/ids.scp dump/test/ids.scp exp/dv/dv_model.npz data/dev/feats.scp \
         data/test/feats.scp "$dnn_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
mkdir -p "$dir/log"
# A seeded order of the training utterances; a share takes its first round(share x N).
cut -d' ' -f1 dump/train/ids.scp | python3 -c "
import random, sys
utts = sorted(sys.stdin.read().split())
random.Random(int(sys.argv[1])).shuffle(utts)
print('\n'.join(utts))" "$seed" | utils/atomic_write.sh "$dir/order"
total=$(wc -l < "$dir/order")
: > "$dir/networks.list"
for s in $shares; do
  n=$(python3 -c "import sys; s = float(sys.argv[1]); assert 0 < s <= 1, s; print(max(1, round(s * int(sys.argv[2]))))" \
      "$s" "$total") || { echo "$0: --shares: $s is not in (0, 1]" >&2; exit 1; }
  w=$dir/s$s
  mkdir -p "$w/dump/train" "$w/dump/dev" "$w/dump/test"
  head -n "$n" "$dir/order" | sort | utils/atomic_write.sh "$w/utts"
  for name in ids.scp numerics.scp outputs.scp utt2num_frames; do
    utils/filter_scp.sh "$w/utts" "dump/train/$name" | utils/atomic_write.sh "$w/dump/train/$name"
  done
  utils/atomic_write.sh "$w/dump/train/frame_rate" < dump/train/frame_rate
  # The subset's marker, as stage 7 leaves one (steps/feature_stats.sh starts from it).
  utils/mark_done.sh --output "$w/dump/train/outputs.scp" "$w/dump/train/.done" "$w/utts" dump/train/.done
  for x in dev test; do  # the build's dev and test inputs, unchanged
    for f in "dump/$x"/*.scp "dump/$x/frame_rate" "dump/$x/utt2num_frames"; do
      if [ -f "$f" ]; then
        utils/atomic_write.sh "$w/dump/$x/${f##*/}" < "$f"
      fi
    done
  done
  steps/feature_stats.sh "$w/dump/train" exp/dv "$w/dump/stats.npz" "$w/features" > "$dir/log/stats_s$s.log"
  for sys in $systems; do
    [ -f "conf/features/$sys.yaml" ] || { echo "$0: no feature system conf/features/$sys.yaml" >&2; exit 1; }
    [ "$(python3 -m vsynth.bin.uses_dvs "conf/features/$sys.yaml")" = false ] \
      || { echo "$0: $sys has DV inputs: this study takes systems without (the DVs' predictor is the build's)" >&2; exit 1; }
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$sys" "$w/dump" conf/features exp/dv "$w/dnn_$sys" "${sys}_s$s" "$s" >> "$dir/networks.list"
  done
done
echo "$0: $(wc -l < "$dir/networks.list") networks ($systems on $shares of $total training utterances) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report data --frame-rate "$(cat dump/train/frame_rate)" "$dir/networks.list" \
  "$dnn_conf" "$dir"

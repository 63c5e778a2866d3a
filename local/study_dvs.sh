#!/usr/bin/env bash
# The number-of-DVs study of issue 14 (the seed's N = 160 dynamic visemes): DVs learnt afresh from
# the build's AAM streams with --num-dvs classes each, their predictor (stage 5) trained on them, and
# the DV and PHDV systems trained and scored with oracle DVs (read off each video: an oracle, in its
# own rows) and with predicted DVs (trained on the jackknifed predicted DVs of the training set,
# "matched": what a user has at synthesis time), on dev and on test. Everything else is the build's:
# its streams, phone-only labels and configs. Choose on dev; test is reported beside it. Writes
# exp/studies/dvs/{RESULTS.md,dvs.png,results.json}.
#   local/study_dvs.sh [--nj 2] [--num-dvs "40 80 160 240"] [--systems "DV PHDV"]
#                      [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
num_dvs="40 80 160 240"
systems="DV PHDV"
dnn_conf=conf/dnn/default.yaml
dv_conf=conf/dv.yaml
dvpred_conf=conf/dvpred.yaml
dir=exp/studies/dvs
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in data/{train,dev,test}/feats.scp exp/labels_ph/{train,dev,test}/.done "$dnn_conf" "$dv_conf" "$dvpred_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 5 first)" >&2; exit 1; }
done
mkdir -p "$dir/log"
: > "$dir/networks.list"
for n in $num_dvs; do
  w=$dir/n$n
  # The build's data dirs without its DVs: stage 4 writes each set's oracle dv.ctm into them.
  for x in train dev test; do
    utils/copy_data_dir.sh --streams true "data/$x" "$w/data/$x"
  done
  { echo "base: $(pwd)/$dv_conf"; echo "num_classes: $n"; } | utils/atomic_write.sh "$w/dv.yaml"
  {
    steps/dv_train.sh --nj "$nj" --dv-config "$w/dv.yaml" "$w/data/train" "$w/dv" "$w/data/dev" "$w/data/test"
    steps/train_dv_predictor.sh --nj "$nj" --cmd "$train_cmd" --dvpred-config "$dvpred_conf" \
      exp/labels_ph/train "$w/data/train/dv.ctm" exp/labels_ph/dev "$w/data/dev/dv.ctm" "$w/dv" "$w/dvpred"
    for x in dev test; do
      steps/predict_dvs.sh "exp/labels_ph/$x" "$w/dvpred" "$w/dvpred/$x"
    done
    steps/score_dvs.sh "$w/dvpred" dev="$w/data/dev/dv.ctm,$w/dvpred/dev/dv.ctm,exp/labels_ph/dev" \
      test="$w/data/test/dv.ctm,$w/dvpred/test/dv.ctm,exp/labels_ph/test"
    for x in train dev test; do
      steps/make_labels.sh "$w/data/$x" "exp/align/$x" "$w/labels/$x"
      steps/make_labels.sh --dv-ctm "$w/dvpred/$x/dv.ctm" "$w/data/$x" "exp/align/$x" "$w/labels_dvpred/$x"
    done
    for d in dump dump_dvpred; do
      labels=$w/labels
      [ "$d" = dump_dvpred ] && labels=$w/labels_dvpred
      for x in train dev test; do
        outputs=true
        [ "$x" = test ] && outputs=false  # the test set's inputs only, as stage 7
        steps/dump_features.sh --outputs "$outputs" "$w/data/$x" "$labels/$x" "$w/dv" "$w/$d/$x"
      done
      steps/feature_stats.sh "$w/$d/train" "$w/dv" "$w/$d/stats.npz" "$w/features_$d"
    done
  } > "$dir/log/prepare_n$n.log" 2>&1 || { echo "$0: preparing N = $n failed: $dir/log/prepare_n$n.log" >&2; exit 1; }
  echo "$0: N = $n: $(grep -h '^dv_learn: ' "$dir/log/prepare_n$n.log" | head -n 1)"
  for s in $systems; do
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$w/dump" conf/features "$w/dv" "$w/dnn_${s}_oracle" "${s}_oracle_n$n" "$n" >> "$dir/networks.list"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$w/dump_dvpred" conf/features "$w/dv" "$w/dnn_${s}_matched" "${s}_matched_n$n" "$n" >> "$dir/networks.list"
  done
done
echo "$0: $(wc -l < "$dir/networks.list") networks ($systems, oracle and matched, at N = $num_dvs) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report dvs --frame-rate "$(cat data/train/frame_rate)" "$dir/networks.list" \
  "$dnn_conf" "$dir"

#!/usr/bin/env bash
# Stage 5 (training): the DV predictor (src/vsynth/dv/predict.py): a frame classifier over the
# phone-only labels' PH features and a semi-Markov decoder of DV durations and bigrams, trained on
# the training set's oracle DVs (stage 4), its decoder weights tuned on dev; and the training set's
# own predicted DVs by a jackknife over --folds (conf/dvpred.yaml), for DNNs trained in the
# matched condition; the folds run as --nj parallel jobs of --cmd. Writes
# <exp>/{predictor.pt,tuning.json,baseline.json,timings.json,train/dv.ctm}.
set -euo pipefail

dvpred_config=conf/dvpred.yaml
features_dir=conf/features
nj=2
cmd=utils/run_local.sh

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 6 ]; then
  echo "Usage: $0 [options] <train-label-dir> <train-dv.ctm> <dev-label-dir> <dev-dv.ctm> <dv-exp-dir> <exp-dir>"
  echo "e.g.: $0 exp/labels_ph/train data/train/dv.ctm exp/labels_ph/dev data/dev/dv.ctm exp/dv exp/dvpred"
  echo "The label dirs are phone-only (steps/make_labels.sh --dv-ctm none)."
  echo "Options: --dvpred-config <yaml> --features-dir <dir> --nj <n> --cmd <cmd>"
  exit 1
fi
train=$1
train_dvs=$2
dev=$3
dev_dvs=$4
dv=$5/dv_model.npz
dir=$6
for f in "$train/.done" "$train_dvs" "$dev/.done" "$dev_dvs" "$dv" "$dvpred_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate dvpred --files "$dvpred_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
features=$(python3 -m vsynth.bin.show_config "$dvpred_config" | sed -n 's/^features: *//p')
inputs=("$train/.done" "$train_dvs" "$dev/.done" "$dev_dvs" "$dv" "${config_files[@]}" "$features_dir/$features.yaml")
. utils/lock.sh "$dir"
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/dvpred.yaml" python3 -m vsynth.bin.show_config "$dvpred_config"
python3 -m vsynth.bin.dv_predict train --config "$dvpred_config" --features-dir "$features_dir" \
  "$train" "$train_dvs" "$dev" "$dev_dvs" "$dv" "$dir" 2>&1 | tee "$dir/log/train.log"
folds=$(python3 -m vsynth.bin.show_config "$dvpred_config" | sed -n 's/^folds: *//p')
rm -f "$dir"/train/fold.*
$cmd --max-jobs-run "$nj" JOB=1:"$folds" "$dir/log/fold.JOB.log" \
  python3 -m vsynth.bin.dv_predict fold --fold JOB --config "$dvpred_config" --features-dir "$features_dir" \
    "$train" "$train_dvs" "$dv" "$dir"
python3 -m vsynth.bin.dv_predict merge "$dir" 2>&1 | tee -a "$dir/log/train.log"
python3 -m vsynth.bin.check_survivors --what "$0 (jackknife)" "$train/labels.scp" "$dir/train/dv.ctm" "$dir/train/bad"
utils/mark_done.sh --output "$dir/predictor.pt" --output "$dir/train/dv.ctm" "$dir/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 4: dynamic visemes. Cuts the training set's AAM trajectories (at its frame_rate, which
# <exp>/frame_rate records for the stages that start from labels) into gestures where the
# acceleration changes sign, clusters them into N classes (conf/dv.yaml), and labels the training
# set and every other given data dir with its DV sequence (<data>/dv.ctm; dev and test get DVs
# from their own video, the oracle). Writes <exp>/{dv_model.npz,inventory.json,report.md,montage.png}.
set -euo pipefail

dv_config=conf/dv.yaml
aam_dir=exp/aam/model   # for the montage of each DV's mean lip-shape trajectory
nj=1                    # k-means restarts run in parallel (the DVs do not depend on it)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 2 ]; then
  echo "Usage: $0 [options] <train-data-dir> <exp-dir> [<data-dir-to-label> ...]"
  echo "e.g.: $0 data/train exp/dv data/dev data/test"
  echo "Options: --dv-config <yaml> --aam-dir <dir> --nj <n>"
  exit 1
fi
train=$1
dir=$2
shift 2
for f in "$train/feats.scp" "$train/phones.ctm" "$dv_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate dv --files "$dv_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
inputs=("$train/feats.scp" "$train/phones.ctm" "${config_files[@]}")
for d in "$@"; do
  [ -f "$d/feats.scp" ] || { echo "$0: expected file $d/feats.scp to exist" >&2; exit 1; }
  inputs+=("$d/feats.scp")
done
. utils/lock.sh "$dir" "$train" "$@"
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir and the DV labels are up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/dv.yaml" python3 -m vsynth.bin.show_config "$dv_config"
aam=()
[ -f "$aam_dir/aam.npz" ] && aam=(--aam "$aam_dir/aam.npz")
python3 -m vsynth.bin.dv_learn --config "$dv_config" --jobs "$nj" "${aam[@]}" --label "$@" -- "$train" "$dir" \
  2>&1 | tee "$dir/log/dv_learn.log"
outs=(--output "$dir/dv_model.npz")
for d in "$train" "$@"; do
  utils/validate_data_dir.sh "$d"
  outs+=(--output "$d/dv.ctm")
done
utils/mark_done.sh "${outs[@]}" "$dir/.done" "${inputs[@]}"

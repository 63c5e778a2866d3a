#!/usr/bin/env bash
# Stage 10: the phone duration model (src/vsynth/duration/model.py): a feed-forward network from each
# phone's stage-6 label (the DV field left out) to its duration, trained on the training set's forced
# alignments and early-stopped on dev; then scored against the alignments of each <name>=<label-dir>
# with the per-phone mean baseline. Writes <exp>/{duration.pt,train.json,scores.json,report.md}.
set -euo pipefail

duration_config=conf/duration.yaml
questions=conf/questions/questions_vsynth.hed

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 3 ]; then
  echo "Usage: $0 [options] <train-label-dir> <dev-label-dir> <exp-dir> [<name>=<label-dir> ...]"
  echo "e.g.: $0 exp/labels_ph/train exp/labels_ph/dev exp/duration dev=exp/labels_ph/dev test=exp/labels_ph/test"
  echo "Options: --duration-config <yaml> --questions <hed>"
  exit 1
fi
train=$1
dev=$2
dir=$3
shift 3
for f in "$train/.done" "$dev/.done" "$duration_config" "$questions"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate duration --files "$duration_config")
mapfile -t config_files <<< "$files"
inputs=("$train/.done" "$dev/.done" "$questions" "${config_files[@]}")
for item in "$@"; do inputs+=("${item#*=}/.done"); done
. utils/lock.sh "$dir"
if up_to_date --options "$*" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/duration.yaml" python3 -m vsynth.bin.show_config "$duration_config"
trained=("$train/.done" "$dev/.done" "$questions" "${config_files[@]}")
if ! up_to_date "$dir/.trained" "${trained[@]}"; then
  python3 -m vsynth.bin.duration train --config "$duration_config" --questions "$questions" "$train" "$dev" "$dir" \
    2>&1 | tee "$dir/log/train.log"
  utils/mark_done.sh --output "$dir/duration.pt" "$dir/.trained" "${trained[@]}"
fi
if [ $# -gt 0 ]; then
  python3 -m vsynth.bin.duration score "$dir" "$@" 2>&1 | tee "$dir/log/score.log"
fi
utils/mark_done.sh --options "$*" --output "$dir/duration.pt" "$dir/.done" "${inputs[@]}"

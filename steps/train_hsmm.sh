#!/usr/bin/env bash
# Stage 8: train the HSMM baseline (src/vsynth/hsmm/model.py): five-state HSMMs of the full-context
# phone labels of <label-dir> (the DV field ignored) over the AAM features of <data-dir> with their
# deltas, decision-tree clustered with MDL. Writes <exp>/{model.npz,train.json,report.md,hsmm.yaml}.
set -euo pipefail

hsmm_config=conf/hsmm.yaml
questions=conf/questions/questions_vsynth.hed

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <label-dir> <data-dir> <exp-dir>"
  echo "e.g.: $0 exp/labels_ph/train data/train exp/hsmm"
  echo "Options: --hsmm-config <yaml> --questions <hed>"
  exit 1
fi
labels=$1
data=$2
dir=$3
for f in "$labels/.done" "$data/feats.scp" "$hsmm_config" "$questions"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate hsmm --files "$hsmm_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
inputs=("$labels/.done" "$data/feats.scp" "$questions" "${config_files[@]}")
. utils/lock.sh "$dir"
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/hsmm.yaml" python3 -m vsynth.bin.show_config "$hsmm_config"
python3 -m vsynth.bin.hsmm train --config "$hsmm_config" --questions "$questions" "$labels" "$data" "$dir" \
  2>&1 | tee "$dir/log/train.log"
utils/mark_done.sh --output "$dir/model.npz" --output "$dir/train.json" "$dir/.done" "${inputs[@]}"

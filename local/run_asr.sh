#!/usr/bin/env bash
# Stage 11 of run.sh: audio-only lip sync of the test set. For each recognition mode of the table's
# rows of recognised phones, recognise the test recordings with no transcript (steps/recognise.sh,
# with the mode's options from <modes>: "<mode> <options>" lines, local/<corpus>/asr_modes), score
# the recognition against the transcript, and synthesise with the row's network from the recognised
# phones (steps/synth_from_phones.sh) into the row's synth dir.
set -euo pipefail

nj=2
cmd=utils/run_local.sh
gv=false
gv_weight=1

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <systems.tsv> <modes> <test-data-dir> <work-dir>"
  echo "e.g.: $0 --nj 2 exp/systems.tsv local/grid/asr_modes data/test exp/asr/test"
  echo "Options: --nj <n> --cmd <runner> --gv true|false --gv-weight <w>"
  exit 1
fi
table=$1
modes=$2
data=$3
w=$4
for f in "$table" "$modes" "$data/wav.scp" "$data/text" "$data/phones.ctm"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done

listed=$(python3 -m vsynth.bin.systems select --timing recognised --columns recognition,dvs,model_dir,synth_dir "$table")
mapfile -t rows <<< "$listed"   # read first: the steps below must not read the rows as their input
for row in "${rows[@]}"; do
  [ -n "$row" ] || continue
  IFS=$'\t' read -r mode dvs model out <<< "$row"
  opts=$(awk -v m="$mode" '$1 == m { $1 = ""; print; found = 1 } END { exit !found }' "$modes") ||
    { echo "$0: $modes has no recognition mode '$mode' (its modes: $(grep -v '^#' "$modes" | cut -d' ' -f1 | xargs))" >&2; exit 1; }
  read -r -a opts <<< "$opts"
  steps/recognise.sh --nj "$nj" --cmd "$cmd" "${opts[@]}" --reference "$data" "$data" "$w/$mode" "$w/$mode/data"
  grep -h "^score_recognition:" "$w/$mode/log/score.log"
  synth_dvs=none
  [ "$dvs" = matched ] && synth_dvs=predicted
  steps/synth_from_phones.sh --gv "$gv" --gv-weight "$gv_weight" --dvs "$synth_dvs" --name "$(basename "$out")" \
    --synth-dir "$out" "$w/$mode/data" "$w/$mode" "$w/$mode" "$model"
done

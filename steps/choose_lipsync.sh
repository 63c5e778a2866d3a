#!/usr/bin/env bash
# Stage 12: choose how local/lipsync.sh, vsynth lipsync and the API's from_audio animate a recording
# with no transcript, on the dev set, never on test: each acoustic model of the table of syntheses
# (the sound itself, steps/synth_acoustic.sh) against recognition (the general English LM of
# steps/recognise.sh, the default mode's, then the default network of <default-system>, as
# local/lipsync.sh does), each scored against the dev set's tracks (<out>/<name>.json). The one of the
# highest mean correlation is written to <default> (one line: acoustic:<name>, or recognise).
# Where the table has no acoustic model there is nothing to choose: recognise is written, nothing run.
set -euo pipefail

nj=2
cmd=utils/run_local.sh
default=exp/default_lipsync
default_system=exp/default_system
work=exp/asr

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <systems.tsv> <dev-data-dir> <out-dir>"
  echo "e.g.: $0 exp/systems.tsv data/dev exp/results/dev_lipsync"
  echo "Options: --nj <n> --cmd <runner> --default <file> --default-system <file> --work <dir>"
  exit 1
fi
table=$1
data=$2
out=$3
x=$(basename "$data")
for f in "$table" "$data/feats.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
listed=$(python3 -m vsynth.bin.systems select --family acoustic --columns name,model_dir "$table")
mapfile -t rows <<< "$listed"
if [ -z "${rows[0]}" ] || [ ! -f "$data/wav.scp" ]; then
  echo recognise | utils/atomic_write.sh "$default"
  echo "$0: no acoustic model (or no dev audio): lip sync recognises the phones ($default)"
  exit 0
fi
items=() names=()
declare -A choice_of
for row in "${rows[@]}"; do
  IFS=$'\t' read -r name model <<< "$row"
  [ -f "$model/.done" ] || { echo "$0: $name: $model is not trained (stage 8); left out"; continue; }
  steps/synth_acoustic.sh "$model" "$data" "$model/synth/$x" | grep -v "^steps/synth_acoustic.sh " || true
  items+=("$name=$model/synth/$x/feats.scp")
  choice_of[$name]=acoustic:${model##*/acoustic_}
  names+=("$name")
done
# recognition as local/lipsync.sh's default does it: the general LM, then the default network
[ -f "$default_system" ] || { echo "$0: expected file $default_system to exist (steps/choose_system.sh)" >&2; exit 1; }
system=$(cat "$default_system")
steps/recognise.sh --nj "$nj" --cmd "$cmd" --mode lm --reference "$data" "$data" "$work/$x/lm" "$work/$x/lm/data" |
  grep "^score_recognition:\|nothing to do" || true
synth_dvs=none
[ "$(python3 -m vsynth.bin.uses_dvs "exp/dnn_$system/features.yaml")" = true ] && synth_dvs=predicted
steps/synth_from_phones.sh --dvs "$synth_dvs" --name "${x}_asr_lm" --synth-dir "exp/dnn_$system/synth/${x}_asr_lm" \
  "$work/$x/lm/data" "$work/$x/lm" "$work/$x/lm" "exp/dnn_$system" | grep -v "^steps/" || true
items+=("recognise=exp/dnn_$system/synth/${x}_asr_lm/feats.scp")
choice_of[recognise]=recognise
names+=(recognise)
steps/score.sh "$data" "$out" "${items[@]}" | grep "^score:\|nothing to do" || true
best=$(python3 -m vsynth.bin.best_system "$out" "${names[@]}")
echo "${choice_of[$best]}" | utils/atomic_write.sh "$default"
echo "$0: on $x, of ${names[*]} (recognise: the general LM, then $system): $best has the highest correlation; local/lipsync.sh, vsynth lipsync and from_audio use ${choice_of[$best]} ($default)"

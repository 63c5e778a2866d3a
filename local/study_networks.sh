#!/usr/bin/env bash
# The part every study (local/study_*.sh) shares: train the networks of its list, synthesise dev
# and test from their labels, and score them. The list has one line per network:
#   <system> <dump-dir> <features-dir> <dv-exp-dir> <exp-dir> <name> <setting> [<dnn-config>]
# (a network without a DNN config of its own takes <dnn-config> of the command line).
# Each is trained by steps/train_dnn.sh (--nj at once, through $train_cmd of cmd.sh), synthesised from
# <dump-dir>/{dev,test} and scored as <name> by steps/score.sh against data/{dev,test} into
# <dir>/scores_{dev,test}. With --resample true each synthesis is first resampled onto data/<set>'s
# frames (a network modelled at another rate). With --report <study> (window, rate, dvs, layers,
# data) vsynth.bin.study_report then writes that study's <dir>/RESULTS.md, plot and results.json, its
# durations at --frame-rate. Reruns redo only what changed.
#   local/study_networks.sh [--nj 2] [--resample false] [--report <study> --frame-rate <fps>] <list> <dnn-config> <dir>
set -euo pipefail

nj=2
resample=false
report=        # the study whose table to write (vsynth.bin.study_report), none if empty
frame_rate=    # with --report: the rate of the study's durations
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [--nj 2] [--resample false] [--report <study> --frame-rate <fps>] <list> <dnn-config> <dir>" >&2
  exit 1
fi
list=$1
dnn_conf=$2
dir=$3
if [ -n "$report" ] && [ -z "$frame_rate" ]; then
  echo "$0: --report $report needs --frame-rate" >&2
  exit 1
fi
n=$(wc -l < "$list")
mkdir -p "$dir/log"
$train_cmd --max-jobs-run "$nj" JOB=1:"$n" "$dir/log/train.JOB.log" \
  "set -- \$(sed -n JOBp $list); steps/train_dnn.sh --features-dir \$3 \$1 \${8:-$dnn_conf} \$2 \$4 \$5"
for x in dev test; do
  scored=()
  while read -r _ d conf dv e name _; do
    steps/synth_dnn.sh --features-dir "$conf" --name "$x" "$e" "$d" "$x" "$dv" > "$e/log/synth_$x.log"
    feats=$e/synth/$x/feats.scp
    if [ "$resample" = true ]; then
      python3 -m vsynth.bin.resample_feats --like "data/$x/feats.scp" "$feats" "$e/synth/${x}_resampled" \
        > "$e/log/resample_$x.log"
      feats=$e/synth/${x}_resampled/feats.scp
    fi
    scored+=("$name=$feats")
  done < "$list"
  steps/score.sh --aam-dir exp/aam/model "data/$x" "$dir/scores_$x" "${scored[@]}" > "$dir/log/score_$x.log"
done
if [ -n "$report" ]; then
  python3 -m vsynth.bin.study_report "$report" --frame-rate "$frame_rate" "$list" "$dir/scores_dev" \
    "$dir/scores_test" "$dir"
  echo "$0: $dir/RESULTS.md"
fi

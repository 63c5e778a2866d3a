#!/usr/bin/env bash
# The part every study (local/study_*.sh) shares: train the networks of its list, synthesise dev
# and test from their labels, and score them. The list has one line per network, its fields
# separated by tabs (a path may hold a space; a line without a tab is split on spaces):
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
fields() {  # a line of the list into the array f
  if [[ "$1" == *$'\t'* ]]; then IFS=$'\t' read -r -a f <<< "$1"; else read -r -a f <<< "$1"; fi
}
n=$(wc -l < "$list")
mkdir -p "$dir/log"
. utils/job_list.sh   # job_line, job_list_cmd
while IFS= read -r line; do
  fields "$line"
  job_line steps/train_dnn.sh --features-dir "${f[2]}" "${f[0]}" "${f[7]:-$dnn_conf}" "${f[1]}" "${f[3]}" "${f[4]}"
done < "$list" > "$dir/log/train.list"
$train_cmd --max-jobs-run "$nj" JOB=1:"$n" "$dir/log/train.JOB.log" "$(job_list_cmd "$dir/log/train.list")"
for x in dev test; do
  scored=()
  while IFS= read -r line; do
    fields "$line"
    d=${f[1]} conf=${f[2]} dv=${f[3]} e=${f[4]} name=${f[5]}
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

#!/usr/bin/env bash
# Stage 8: train every model of the table of syntheses (exp/systems.tsv), one job per model dir,
# through the job runner: the DNNs (steps/train_dnn.sh, on <dump> or, for DVs predicted in
# training, <dump-predicted>), the HSMM (steps/train_hsmm.sh, on the phone-only labels) and the
# dominance model (steps/train_dominance.sh). The longest jobs go first, so that the short ones fill
# the slots the networks leave at the end. A trained model is skipped by its own step.
set -euo pipefail

nj=2                          # jobs at once (cores)
cmd=utils/run_local.sh
num_procs=1                   # processes per DNN (>1: data-parallel, torchrun; each job takes that many cores)
dump=dump                     # feature archives with oracle DVs
dump_predicted=dump_dvpred    # with predicted (jackknife) DVs
dump_acoustic=dump_acoustic   # the acoustic models' filterbank dumps (<dump-acoustic>/<key>/{train,dev})
log_dir=exp/log
aam_dir=exp/aam/model         # the AAM, for a sequence model's closure filter (steps/train_dnn.sh)

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <systems.tsv> <train-data-dir> <phone-label-dir> <dv-exp-dir>"
  echo "e.g.: $0 --nj 2 exp/systems.tsv data/train exp/labels_ph/train exp/dv"
  echo "Options: --nj <n> --cmd <runner> --num-procs <n> --dump <dir> --dump-predicted <dir> --dump-acoustic <dir>"
  echo "         --log-dir <dir> --aam-dir <dir>"
  exit 1
fi
table=$1
data=$2
labels=$3
dv=$4
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }
[[ "$num_procs" =~ ^[1-9][0-9]*$ ]] || { echo "$0: --num-procs $num_procs: must be a positive integer" >&2; exit 1; }

# One line per model: the command that trains it, longest first: the acoustic models and the
# sequence models (one process each), dominance (its sampler), the DNNs with DV inputs, the other
# DNNs, the HSMM.
mkdir -p "$log_dir"
list=$log_dir/train_systems.list
. utils/job_list.sh   # job_line, job_list_cmd
dnn_rows=$(python3 -m vsynth.bin.systems select --family dnn --timing aligned --columns model,features,dvs,config,model_dir "$table")
{
  python3 -m vsynth.bin.systems select --family acoustic --columns config,model_dir "$table" | sort -u |
    while IFS=$'\t' read -r config dir; do
      job_line steps/train_acoustic.sh "$config" "$dump_acoustic/$(python3 -m vsynth.bin.acoustic_key "$config")" "$dir"
    done
  while IFS=$'\t' read -r model features dvs config dir; do
    [ -n "$model" ] && [ "$model" != dnn ] || continue
    d=$dump
    [ "$dvs" = matched ] && d=$dump_predicted
    job_line steps/train_dnn.sh --train-data "$data" --aam-dir "$aam_dir" "$features" "$config" "$d" "$dv" "$dir"
  done <<< "$dnn_rows" | awk '!seen[$NF]++'
  python3 -m vsynth.bin.systems select --family dominance --columns config,model_dir "$table" | sort -u |
    while IFS=$'\t' read -r config dir; do job_line steps/train_dominance.sh --dominance-config "$config" "$data" "$dir"; done
  for with_dvs in true false; do
    while IFS=$'\t' read -r model features dvs config dir; do
      [ "$model" = dnn ] || continue
      { [ "$dvs" = - ] && [ "$with_dvs" = true ]; } || { [ "$dvs" != - ] && [ "$with_dvs" = false ]; } && continue
      d=$dump
      [ "$dvs" = matched ] && d=$dump_predicted
      job_line steps/train_dnn.sh --num-procs "$num_procs" "$features" "$config" "$d" "$dv" "$dir"
    done <<< "$dnn_rows" | awk '!seen[$NF]++'   # a model dir once (oracle and pred rows share their network)
  done
  python3 -m vsynth.bin.systems select --family hsmm --columns config,model_dir "$table" | sort -u |
    while IFS=$'\t' read -r config dir; do job_line steps/train_hsmm.sh --hsmm-config "$config" "$labels" "$data" "$dir"; done
} > "$list"
n=$(wc -l < "$list")
[ "$n" -gt 0 ] || { echo "$0: $table lists no model to train" >&2; exit 1; }
at_once=$(( nj / num_procs ))
[ "$at_once" -ge 1 ] || at_once=1
echo "$0: training $n models, $at_once at a time (the list: $list)"
$cmd --max-jobs-run "$at_once" --num-threads "$num_procs" JOB=1:"$n" "$log_dir/train_systems.JOB.log" \
  "$(job_list_cmd "$list")"
for ((i = 1; i <= n; i++)); do
  grep -h "^dnn_train:\|^acoustic_train:\|^hsmm: trained\|^dominance: trained\|nothing to do" "$log_dir/train_systems.$i.log" | tail -n 1 |
    sed "s#^#$(sed -n "${i}p" "$list" | awk '{print $NF}'): #"
done

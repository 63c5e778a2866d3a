#!/usr/bin/env bash
# Stage 9: synthesise a set with every system of the table of syntheses (exp/systems.tsv) on its
# aligned phone timings, one job per synthesis through the job runner: the DNNs' forward pass + MLPG
# (steps/synth_dnn.sh; inputs with oracle DVs from <dump>, with predicted ones from
# <dump-predicted>), the HSMM (steps/synth_hsmm.sh, on the phone-only labels), the dominance model
# (steps/synth_dominance.sh) and the DV decoder (steps/dv_decode.sh, on the oracle or predicted DVs).
# Each writes the row's <synth_dir>/feats.scp; a finished synthesis is skipped by its own step.
set -euo pipefail

nj=2
cmd=utils/run_local.sh
dump=dump                     # inputs with oracle DVs (<dump>/<set>)
dump_predicted=dump_dvpred    # inputs with predicted DVs
phone_labels=exp/labels_ph    # phone-only labels (<phone-labels>/<set>), the HSMM's
predicted_dvs=exp/dvpred      # predicted DVs (<predicted-dvs>/<set>/dv.ctm), the DV decoder's
dv_dir=exp/dv                 # the DV model (stage 4)
aam_dir=exp/aam/model         # the AAM, the DV decoder's
gv=false                      # DNNs: MLPG with global variance
gv_weight=1
log_dir=exp/log

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <systems.tsv> <data-dir>"
  echo "e.g.: $0 --nj 2 exp/systems.tsv data/test"
  echo "Options: --nj <n> --cmd <runner> --dump <dir> --dump-predicted <dir> --phone-labels <dir> --predicted-dvs <dir>"
  echo "         --dv-dir <dir> --aam-dir <dir> --gv true|false --gv-weight <w> --log-dir <dir>"
  exit 1
fi
table=$1
data=$2
x=$(basename "$data")
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }

mkdir -p "$log_dir"
list=$log_dir/synth_systems.list
. utils/job_list.sh   # job_line, job_list_cmd
python3 -m vsynth.bin.systems select --timing aligned --columns family,dvs,model_dir,synth_dir "$table" |
  while IFS=$'\t' read -r family dvs model out; do
    case $family in
      dnn)
        d=$dump require=false
        [ "$dvs" != - ] && require=true
        [ "$dvs" = pred ] || [ "$dvs" = matched ] && d=$dump_predicted
        job_line steps/synth_dnn.sh --gv "$gv" --gv-weight "$gv_weight" --require-dvs "$require" --out-dir "$out" "$model" \
          "$d" "$x" "$dv_dir" ;;
      hsmm) job_line steps/synth_hsmm.sh "$model" "$phone_labels/$x" "$out" ;;
      dominance) job_line steps/synth_dominance.sh "$model" "$data" "$out" ;;
      dvdecode)
        ctm=$data/dv.ctm
        [ "$dvs" = pred ] && ctm=$predicted_dvs/$x/dv.ctm
        job_line steps/dv_decode.sh "$dv_dir" "$ctm" "$aam_dir" "$out" ;;
      *) echo "$0: $table: no synthesis for model family '$family'" >&2; exit 1 ;;
    esac
  done > "$list"
n=$(wc -l < "$list")
[ "$n" -gt 0 ] || { echo "$0: $table lists no system to synthesise" >&2; exit 1; }
echo "$0: $n syntheses of $data, $nj at a time (the list: $list)"
$cmd --max-jobs-run "$nj" JOB=1:"$n" "$log_dir/synth_systems.JOB.log" "$(job_list_cmd "$list")"
for ((i = 1; i <= n; i++)); do   # each synthesis' summary, or why it had nothing to do
  grep -h "^dnn_synth: \(synthesised\|wrote\)\|^hsmm: synthesised\|^dominance: synthesised\|^dv_decode:\|nothing to do" \
    "$log_dir/synth_systems.$i.log" | tail -n 1
done

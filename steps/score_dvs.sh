#!/usr/bin/env bash
# Stage 5 (report): predicted DVs against the oracle DVs (stage 4's, read off each utterance's
# video) and against the phone baseline (each phone's most frequent DV): frame accuracy, boundary
# precision/recall within 20 ms, DVs per second. Writes <exp>/{report.md,scores.json}, or with
# --out-dir <dir> (a new set scored by a trained predictor) <dir>/{report.md,scores.json}, leaving the
# predictor's own report as it was.
set -euo pipefail

out_dir=

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 2 ]; then
  echo "Usage: $0 [--out-dir <dir>] <predictor-exp-dir> <name>=<oracle-dv.ctm>,<predicted-dv.ctm>,<phone-label-dir> ..."
  echo "e.g.: $0 exp/dvpred test=data/test/dv.ctm,exp/dvpred/test/dv.ctm,exp/labels_ph/test"
  exit 1
fi
dir=$1
shift
out=${out_dir:-$dir}
inputs=("$dir/.done")  # the predictor
for item in "$@"; do
  IFS=, read -r oracle predicted labels <<< "${item#*=}"
  for f in "$oracle" "$predicted" "$labels/.done"; do
    [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
    inputs+=("$f")
  done
done
. utils/lock.sh "$out/score"
if up_to_date --options "$*" "$out/score/.done" "${inputs[@]}"; then
  echo "$0: $out/report.md is up to date; nothing to do"
  exit 0
fi
rm -f "$out/score/.done"
mkdir -p "$out/log"
python3 -m vsynth.bin.dv_predict score --out-dir "$out" "$dir" "$@" 2>&1 | tee "$out/log/score.log"
utils/mark_done.sh --options "$*" --output "$out/report.md" "$out/score/.done" "${inputs[@]}"

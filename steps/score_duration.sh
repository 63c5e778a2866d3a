#!/usr/bin/env bash
# Scores a trained phone duration model (stage 10's) on sets of labels it was not scored on at
# training time, e.g. new clips of the speaker: RMSE, correlation and total-duration error against
# each set's forced-alignment durations, with the per-phone mean baseline. Writes
# <out-dir>/{report.md,scores.json} and leaves the model's dir (its own report included) as it was.
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 3 ]; then
  echo "Usage: $0 <duration-exp-dir> <out-dir> <name>=<label-dir> ..."
  echo "e.g.: $0 exp/duration exp/duration_new new=exp/labels_ph/new"
  exit 1
fi
dir=$1
out=$2
shift 2
[ -f "$dir/.done" ] || { echo "$0: expected file $dir/.done to exist (a finished duration model, stage 10)" >&2; exit 1; }
mkdir -p "$out"
[ "$(cd "$dir" && pwd -P)" != "$(cd "$out" && pwd -P)" ] \
  || { echo "$0: <out-dir> is the model's own dir $dir: give another (steps/train_duration.sh scores there)" >&2; exit 1; }
inputs=("$dir/.done")  # the model, finished
for item in "$@"; do
  case "$item" in *=*) ;; *) echo "$0: expected <name>=<label-dir>, got '$item'" >&2; exit 1 ;; esac
  [ -f "${item#*=}/.done" ] || { echo "$0: expected file ${item#*=}/.done to exist (labels of stage 6)" >&2; exit 1; }
  inputs+=("${item#*=}/.done")
done
. utils/lock.sh "$out"
if up_to_date --options "$*" "$out/.done" "${inputs[@]}"; then
  echo "$0: $out/report.md is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
python3 -m vsynth.bin.duration score --out-dir "$out" "$dir" "$@" 2>&1 | tee "$out/log/score.log"
utils/mark_done.sh --options "$*" --output "$out/report.md" --output "$out/scores.json" "$out/.done" "${inputs[@]}"

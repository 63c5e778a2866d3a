#!/usr/bin/env bash
# Marks a stage complete, after verifying its outputs (vsynth.utils.stamp):
#   utils/mark_done.sh [--options <string>] [--per-utterance] [--output <file-or-dir>]... <marker> <input>...
# Each output must exist and not be empty, and every record an output scp points at must lie wholly
# inside its archive; otherwise nothing is marked and the culprit is named. The marker records the
# signatures of the inputs and outputs, the run of each stage that wrote an input (utils/up_to_date.sh
# checks them), the stage number ($VSYNTH_STAGE, set by run.sh) and the step's command; it is
# written atomically and registered as the producer of each output. --per-utterance: the stage's
# outputs are per utterance, so utterances that leave its inputs are dropped from them, not redone.
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --options|--output) [ $# -ge 2 ] || { echo "$0: $1 needs a value" >&2; exit 2; }; args+=("$1" "$2"); shift 2 ;;
    --per-utterance) args+=("$1"); shift ;;
    *) break ;;
  esac
done
[ $# -ge 1 ] || { echo "Usage: $0 [--options <string>] [--per-utterance] [--output <path>]... <marker> <input>..." >&2; exit 2; }
exec python3 -m vsynth.bin.stamp write "${args[@]}" -- "$@"

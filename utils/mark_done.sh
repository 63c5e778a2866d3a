#!/usr/bin/env bash
# Marks a stage complete, after verifying its outputs (vsynth.utils.stamp):
#   utils/mark_done.sh [--options <string>] [--output <file-or-dir>]... <marker> <input>...
# Each output must exist and not be empty, and every archive an output scp points at must exist
# and be long enough for its offsets; otherwise nothing is marked and the culprit is named. The
# marker records the signatures of the inputs (utils/up_to_date.sh checks them) and is written
# atomically.
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --options|--output) [ $# -ge 2 ] || { echo "$0: $1 needs a value" >&2; exit 2; }; args+=("$1" "$2"); shift 2 ;;
    *) break ;;
  esac
done
[ $# -ge 1 ] || { echo "Usage: $0 [--options <string>] [--output <path>]... <marker> <input>..." >&2; exit 2; }
exec python3 -m vsynth.bin.stamp write "${args[@]}" -- "$@"

#!/usr/bin/env bash
# Whether a stage is up to date (vsynth.utils.stamp, its chain of markers):
#   utils/up_to_date.sh [--options <string>] <marker> <input>...
# Exit 0: the marker records exactly the current inputs and options, its outputs are intact, and
# every stage that wrote an input is the very run it read. Exit 1: redo it (the reason is printed:
# "<marker>: redoing: input data/x/text changed"). Exit 3: refuse, with one line naming the earlier
# stage that is unfinished, damaged or not current and the command that reruns it. Steps call it
# through the up_to_date function of utils/stamps.sh, which stops the step on a refusal.
# Inputs may be files or directories. The marker is written by utils/mark_done.sh with the same
# inputs and options.
options=
if [ "${1:-}" = "--options" ]; then
  [ $# -ge 2 ] || { echo "$0: --options needs a value" >&2; exit 2; }
  options=$2
  shift 2
fi
[ $# -ge 1 ] || { echo "Usage: $0 [--options <string>] <marker> <input>..." >&2; exit 2; }
exec python3 -m vsynth.bin.stamp check --what "${VSYNTH_STEP:-$0}" --options "$options" -- "$@"

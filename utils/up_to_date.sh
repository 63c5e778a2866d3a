#!/usr/bin/env bash
# Succeeds when a stage's completion marker records exactly the current inputs and options and its
# outputs still exist (vsynth.utils.stamp):
#   utils/up_to_date.sh [--options <string>] <marker> <input>...
# Inputs may be files or directories. A settings file counts by its parsed settings (comments do
# not), a small file by its content, an scp also by the files it points at. When the marker exists
# but no longer holds, the reason is printed ("<marker>: redoing: input data/x/text changed").
# The marker is written by utils/mark_done.sh with the same inputs and options.
options=
if [ "${1:-}" = "--options" ]; then
  [ $# -ge 2 ] || { echo "$0: --options needs a value" >&2; exit 2; }
  options=$2
  shift 2
fi
[ $# -ge 1 ] || { echo "Usage: $0 [--options <string>] <marker> <input>..." >&2; exit 2; }
[ -f "$1" ] || exit 1
exec python3 -m vsynth.bin.stamp check --options "$options" -- "$@"

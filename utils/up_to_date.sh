#!/usr/bin/env bash
# Succeeds when a stage's completion marker exists, every given input exists, and none of them is
# newer than the marker:
#   utils/up_to_date.sh <marker> <input>...
# (icefall's .done files). Inputs may be files or directories (searched recursively). A missing
# input is never up to date: the stage runs and says what is missing.
[ $# -ge 1 ] || { echo "Usage: $0 <marker> <input>..." >&2; exit 2; }
marker=$1
shift
[ -f "$marker" ] || exit 1
for input in "$@"; do
  [ -e "$input" ] || exit 1
done
[ $# -eq 0 ] && exit 0
[ -z "$(find "$@" -newer "$marker" -print -quit)" ]

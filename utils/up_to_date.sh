#!/usr/bin/env bash
# Succeeds when a stage's completion marker exists and none of the given inputs is newer than it:
#   utils/up_to_date.sh <marker> <input>...
# (icefall's .done files). Inputs may be files or directories (searched recursively).
[ $# -ge 1 ] || { echo "Usage: $0 <marker> <input>..." >&2; exit 2; }
marker=$1
shift
[ -f "$marker" ] || exit 1
[ $# -eq 0 ] && exit 0
[ -z "$(find "$@" -newer "$marker" -print -quit)" ]

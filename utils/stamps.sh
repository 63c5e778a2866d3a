#!/usr/bin/env bash
# Sourced by steps (after path.sh): the up-to-date check that stops the step on a refusal.
#   if up_to_date [--options <string>] <marker> <input>...; then echo "nothing to do"; exit 0; fi
# returns 0 (up to date) or 1 (redo: the step goes on and redoes its work); where something the
# step reads is unfinished, damaged or not current (exit 3 of utils/up_to_date.sh), the one line
# naming the stage to rerun has been printed and the step exits 3, having touched nothing.
up_to_date() {
  local rc=0
  VSYNTH_STEP=${VSYNTH_STEP:-$0} utils/up_to_date.sh "$@" || rc=$?
  [ "$rc" -le 1 ] || exit "$rc"
  return "$rc"
}

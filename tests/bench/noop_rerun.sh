#!/usr/bin/env bash
# The cost of the chain of stamps on a no-op rerun of a finished recipe (issue 46):
#   tests/bench/noop_rerun.sh [<recipe-dir>]     (default: the current dir, e.g. a finished GRID s1 build)
# Reruns ./run.sh (every stage finds itself up to date) and reports the wall time of the rerun, the
# number of up-to-date checks and the seconds spent in them (each check's process, from its start
# to its end, as vsynth.bin.stamp measures it: Python's start-up is not counted, about 0.1 s each).
set -euo pipefail
dir=${1:-.}
cd "$dir"
times=$(mktemp)
markers_before=$(find exp data dump* -name .done -type f -print0 2>/dev/null | sort -z | xargs -0 sha256sum | sha256sum)
start=$(date +%s.%N)
VSYNTH_STAMP_TIMES=$times ./run.sh "$@" > exp/log/noop_rerun.log 2>&1
end=$(date +%s.%N)
markers_after=$(find exp data dump* -name .done -type f -print0 2>/dev/null | sort -z | xargs -0 sha256sum | sha256sum)
redone=$(grep -c "redoing" exp/log/noop_rerun.log || true)
awk -v wall="$(echo "$end - $start" | bc)" -v redone="$redone" \
  -v same="$([ "$markers_before" = "$markers_after" ] && echo yes || echo NO)" '
  $1 == "check" { n++; s += $2; if ($2 > m) { m = $2; mm = $3 } }
  END {
    printf "no-op rerun: %.1f s wall; %d checks, %.2f s in them (slowest %.2f s: %s); %d stages redone; markers unchanged: %s\n",
      wall, n, s, m, mm, redone, same
  }' "$times"
rm -f "$times"

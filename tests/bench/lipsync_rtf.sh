#!/usr/bin/env bash
# Benchmark (not a test): audio to mp4 on one core through local/lipsync.sh, split into recognition
# and synthesis (labels, DVs, DNN, rendering), as real-time factors (wall time over seconds of audio),
# with a finished run's models. Pinned to one CPU (taskset), one thread.
#   tests/bench/lipsync_rtf.sh [--mode lm] [other lipsync options] <audio>...
# e.g. tests/bench/lipsync_rtf.sh exp/lipsync/espeak.wav
#      tests/bench/lipsync_rtf.sh --mode grammar --grammar local/grid/grid.jsgf data/local/grid/wav/s1-bbaz6p.wav
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
[ $# -ge 1 ] || { echo "Usage: $0 [lipsync options] <audio>..." >&2; exit 1; }
work=$(mktemp -d exp/bench_lipsync.XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
pin=(taskset -c 0)
command -v taskset > /dev/null || pin=()
start=$EPOCHREALTIME
"${pin[@]}" local/lipsync.sh "$@" "$work/out" > "$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
end=$EPOCHREALTIME
python3 - "$start" "$end" "$work/out" <<'PY'
import sys
from pathlib import Path

start, end, out = float(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3])
wall_rec, audio = (float(x) for x in (out / "work/lipsync/asr/split/1/timing").read_text().split())
total = end - start
print(f"recognition: {wall_rec:.1f} s for {audio:.1f} s of audio, real-time factor {wall_rec / audio:.2f} on one core")
print(f"recognition + synthesis (to mp4): {total:.1f} s, real-time factor {total / audio:.2f} on one core")
for line in (out / "text").read_text().splitlines():
    print("recognised:", line)
PY

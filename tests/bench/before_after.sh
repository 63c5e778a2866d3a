#!/usr/bin/env bash
# Benchmark (not a test): the speed benchmarks on an earlier revision's code and on this checkout's,
# side by side in one run on this machine (issue 20's before/after tables), with a finished build's
# models and data. The benchmark scripts are this checkout's for both; each revision fits with its
# own conf/aam.yaml. Everything runs pinned to one CPU (taskset) with one thread, --repeats times,
# before and after alternately (so a drift of the machine hits both).
#   tests/bench/before_after.sh [--rev 8596203] [--videos 10] [--repeats 2] [--profile 15]
#                               [--benchmarks "aam synthesis sparse"]
#     aam:       tests/bench/aam_speed.py (fit, tracking, decoding, dlib; accuracy against dlib)
#     synthesis: tests/bench/synthesis.py (labels -> AAM trajectory real-time factor, rendering)
#     sparse:    tests/bench/sparse_layer.py (the sparse first layer against its floor)
set -euo pipefail
cd "$(dirname "$0")/../.."
rev=8596203
videos=10
repeats=2
profile=0
benchmarks="aam synthesis sparse"
. ./path.sh
. utils/parse_options.sh
for f in exp/aam/model/aam.npz data/test/video.scp exp/dnn_PHDV/best.pt dump/stats.npz exp/dv/dv_model.npz; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
before=$(mktemp -d /tmp/vsynth_before.XXXXXX)
trap 'rm -rf "$before"' EXIT
git archive "$rev" src conf | tar -x -C "$before" || { echo "$0: cannot read revision $rev" >&2; exit 1; }
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
pin=(taskset -c 0)
command -v taskset > /dev/null || pin=()
run() {  # <label> <src dir> <aam config> <benchmark>
  local code="revision $rev"
  [ "$1" = after ] && code="$(git rev-parse --short HEAD) and the working tree"
  echo "### $4, $1 ($code)"
  case $4 in
    aam) PYTHONPATH=$2 "${pin[@]}" python3 tests/bench/aam_speed.py --config "$3" --profile "$profile" \
           exp/aam/model/aam.npz data/test/video.scp "$videos" ;;
    synthesis) PYTHONPATH=$2 "${pin[@]}" python3 tests/bench/synthesis.py exp/dnn_PHDV data/test dump/stats.npz \
                 exp/dv/dv_model.npz exp/aam/model/aam.npz ;;
    sparse) PYTHONPATH=$2 "${pin[@]}" python3 tests/bench/sparse_layer.py --dump dump/train --stats dump/stats.npz ;;
    *) echo "$0: unknown benchmark $4" >&2; exit 1 ;;
  esac
  echo
}
for b in $benchmarks; do
  for _ in $(seq "$repeats"); do
    run before "$before/src" "$before/conf/aam.yaml" "$b"
    run after "$PWD/src" conf/aam.yaml "$b"
  done
done

#!/usr/bin/env bash
# Benchmark (not a test): wall time to generate the synthetic corpus (plan + render over nj jobs +
# preview), as stage 0 does it. Goal: 300 utterances in <= 2 minutes on a 2-core machine.
#   tests/bench/synthetic_corpus.sh [num-utts] [nj]
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
num_utts=${1:-300}
nj=${2:-$(nproc)}
work=$(mktemp -d "${TMPDIR:-/tmp}/bench_synthetic.XXXXXX")
trap 'rm -rf "$work"' EXIT
start=$EPOCHREALTIME
local/synthetic/data_prep.sh --nj "$nj" --num-utts "$num_utts" --seed 1 "$work/cache" "$work/data" > "$work/log" 2>&1 \
  || { tail -n 20 "$work/log" >&2; exit 1; }
end=$EPOCHREALTIME
frames=$(python3 -c "import glob, numpy as np, sys; print(sum(np.load(f, mmap_mode='r').shape[0] for f in glob.glob(sys.argv[1] + '/cache/*/landmarks/*.npy')))" "$work")
python3 -c "import sys; n, t, f = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[4]); print(f'{n} utterances ({f} frames) with nj={sys.argv[3]}: {t:.1f} s = {f / t:.0f} frames/s')" \
  "$num_utts" "$(python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$end")" "$nj" "$frames"

#!/usr/bin/env bash
# Benchmark (not a test): stage 8's training throughput with 1 process and with --num-procs 2
# (torchrun, DistributedDataParallel over gloo), and the dev loss after the same epochs, in one run.
# Run it in a recipe dir whose stage 7 is done:
#   tests/bench/ddp_speed.sh [--system PHDV] [--epochs 3] [--dnn-config conf/dnn/default.yaml]
# Writes exp/bench_ddp/{1proc,1proc_2threads,2procs}/ and prints a table of frames/s and losses.
set -euo pipefail

system=PHDV
epochs=3
dnn_config=conf/dnn/default.yaml
. ./path.sh
. utils/parse_options.sh

dir=exp/bench_ddp
mkdir -p "$dir"
for run in 1proc:1:1 1proc_2threads:1:2 2procs:2:1; do
  IFS=: read -r name procs threads <<< "$run"
  printf 'base: %s\nmax_epochs: %s\npatience: %s\nthreads: %s\n' "$(realpath "$dnn_config")" "$epochs" "$epochs" \
    "$threads" > "$dir/$name.yaml"
  rm -rf "${dir:?}/$name"
  OMP_NUM_THREADS=$threads steps/train_dnn.sh --num-procs "$procs" "$system" "$dir/$name.yaml" dump exp/dv \
    "$dir/$name" > /dev/null
done
python3 - "$dir" "$system" "$epochs" <<'EOF'
import json
import sys
from pathlib import Path

d, system, epochs = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
frames = json.loads((d / "1proc/input.json").read_text())["train_frames"]
print(f"| {system}, {frames} training frames | processes x threads | frames/s (mean of epochs 2-{epochs}) "
      f"| speed-up | train loss | dev loss, epoch {epochs} |")
print("|---|---|---|---|---|---|")
base = None
for name, shape in (("1proc", "1 x 1"), ("1proc_2threads", "1 x 2"), ("2procs", "2 x 1")):
    h = json.loads((d / name / "history.json").read_text())
    secs = h["seconds"][1:] or h["seconds"]
    rate = frames / (sum(secs) / len(secs))
    base = base or rate
    print(f"| {name} | {shape} | {rate:.0f} | {rate / base:.2f} | {h['train'][-1]:.5f} | {h['dev'][-1]:.5f} |")
EOF

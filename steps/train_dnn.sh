#!/usr/bin/env bash
# Stage 8: train the DNN of one system on the feature archives: the inputs of a feature system
# (<features-dir>/<system>.yaml) and the network and training of a DNN config (conf/dnn/*.yaml).
# Writes <exp>/{config.yaml (resolved),features.yaml,input.json,stats.npz,epoch-N.pt,best.pt,history.json,curve.png,log/train.log}.
# A finished system is skipped; --resume true (default) continues a killed run from its last epoch.
# --num-procs N > 1 trains data-parallel in N processes on this machine (torchrun, DistributedDataParallel
# over gloo): the config's batch_size is the global batch, split among them; the same network as one
# process learns, rounding aside (src/vsynth/dnn/distributed.py). Give the job N cores.
# A sequence model's config that names a closure filter (closures: conf/closures.yaml) has it fitted
# on <train-data>'s track and phones into <exp>/closures.npz (src/vsynth/aam/closures.py), which every
# synthesis of the system then applies; a change of the filter's settings refits it, not the network.
set -euo pipefail

resume=true
features_dir=conf/features
num_procs=1
train_data=data/train    # the closure filter's training set: its track (feats.scp) and phones.ctm
aam_dir=exp/aam/model    # the AAM that maps the track to landmarks (the filter's apertures)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 5 ]; then
  echo "Usage: $0 [options] <system> <dnn-config> <dump-dir> <dv-exp-dir> <exp-dir>"
  echo "e.g.: $0 PHDV conf/dnn/default.yaml dump exp/dv exp/dnn_PHDV"
  echo "Options: --resume true|false --features-dir <dir> --num-procs <n> --train-data <dir> --aam-dir <dir>"
  exit 1
fi
system=$1
config=$2
dump=$3
dv=$4/dv_model.npz
dir=$5
[[ "$num_procs" =~ ^[1-9][0-9]*$ ]] || { echo "$0: --num-procs $num_procs: must be a positive integer" >&2; exit 1; }
for f in "$features_dir/$system.yaml" "$config" "$dump/stats.npz" "$dump/train/ids.scp" "$dump/dev/ids.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
dv_model=none
[ -f "$dv" ] && dv_model=$dv
files=$(python3 -m vsynth.bin.show_config --validate dnn --files "$config")  # the config and its base chain
mapfile -t config_files <<< "$files"
. utils/lock.sh "$dir"
# What the network is trained on: its settings, its inputs, the archives and statistics, the DVs.
inputs=("$features_dir/$system.yaml" "${config_files[@]}" "$dump/stats.npz")
for x in train dev; do
  for name in ids numerics outputs; do inputs+=("$dump/$x/$name.scp"); done
done
[ "$dv_model" != none ] && inputs+=("$dv_model")
closures=$(python3 -c 'import sys
from vsynth.dnn.config import load_network_config
print(getattr(load_network_config(sys.argv[1]), "closures", ""))' "$config")
[ -z "$closures" ] || [ -f "$closures" ] || { echo "$0: $config: closures: expected file $closures to exist" >&2; exit 1; }

closure_filter() {
  # The closure filter beside the network: refitted where its settings or training data change;
  # removed where the config names none.
  if [ -z "$closures" ]; then
    rm -f "$dir/closures.npz" "$dir/.closures_done"
    return 0
  fi
  local cl_inputs=("$closures" "$train_data/feats.scp" "$train_data/phones.ctm" "$train_data/frame_rate"
                   "$aam_dir/aam.npz" "$aam_dir/background.json")
  if up_to_date "$dir/.closures_done" "${cl_inputs[@]}"; then
    echo "$0: $dir/closures.npz is up to date"
    return 0
  fi
  rm -f "$dir/.closures_done"
  python3 -m vsynth.bin.closures_fit --config "$closures" "$train_data" "$aam_dir" "$dir/closures.npz" \
    > "$dir/log/closures.log" 2>&1 || { cat "$dir/log/closures.log" >&2; exit 1; }
  grep -E "^closures_fit: [^{]" "$dir/log/closures.log"
  utils/mark_done.sh --output "$dir/closures.npz" "$dir/.closures_done" "${cl_inputs[@]}"
}

if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is trained; nothing to do"
  closure_filter
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/features.yaml" < "$features_dir/$system.yaml"
launch=(python3)
# torchrun on this machine, on a free port of its own (--standalone): several trainings can run at
# once. Process 0 writes the log; each process uses the config's torch threads.
if [ "$num_procs" -gt 1 ]; then
  export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
  launch=(python3 -m torch.distributed.run --standalone --monitor-interval 0.5 --nnodes 1 --nproc-per-node "$num_procs")
fi
"${launch[@]}" -m vsynth.bin.dnn_train --config "$config" --features "$system" --features-dir "$features_dir" \
  --resume "$resume" "$dump" "$dv_model" "$dir" > "$dir/log/train.log" 2>&1 \
  || { tail -n 20 "$dir/log/train.log" >&2; exit 1; }
# The normalisation the system was trained with (stage 9 reads it).
utils/atomic_write.sh "$dir/stats.npz" < "$dump/stats.npz"
grep -E "^dnn_train:" "$dir/log/train.log"
utils/mark_done.sh --output "$dir/best.pt" --output "$dir/input.json" --output "$dir/stats.npz" \
  "$dir/.done" "${inputs[@]}"
closure_filter

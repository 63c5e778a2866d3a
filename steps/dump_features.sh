#!/usr/bin/env bash
# Stage 6: feature archives of one data dir: compact inputs (unit ids and numerics per frame, from
# which the K=33 window, contexts and acoustic classes are expanded at training time) built from
# stage 5's labels alone, and outputs (the AAM vector of <data>/feats.scp with deltas and
# delta-deltas), as ark/scp in <dump-dir>. Streams are length-checked against each other
# (--tolerance frames); utterances beyond it are named and dropped (95% rule).
set -euo pipefail

tolerance=5
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <label-dir> <dv-exp-dir> <dump-dir>"
  echo "e.g.: $0 data/train exp/labels/train exp/dv dump/train"
  echo "Options: --tolerance <frames>"
  exit 1
fi
data=$1
labels=$2
dv=$3/dv_model.npz
dir=$4
for f in "$data/feats.scp" "$data/frame_rate" "$labels/labels.scp" "$labels/.done"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
dv_model=none
[ -f "$dv" ] && dv_model=$dv
if utils/up_to_date.sh "$dir/.done" "$data/feats.scp" "$labels/.done"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dump_features dump --tolerance "$tolerance" "$labels" "$data" "$dv_model" "$dir" \
  2>&1 | tee "$dir/log/dump.log"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/utt2num_frames" "$dir/bad"
touch "$dir/.done"

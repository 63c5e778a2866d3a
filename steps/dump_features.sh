#!/usr/bin/env bash
# Stage 6: feature archives of one data dir: compact inputs (unit ids and numerics per frame, from
# which the K=33 window, contexts and acoustic classes are expanded at training time) and outputs
# (the AAM vector with deltas and delta-deltas), as ark/scp in <dump-dir>. Streams are length-checked
# against each other (--tolerance frames); utterances beyond it are named and dropped (95% rule).
set -euo pipefail

tolerance=5
pause_threshold=0.1
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <word-ctm> <dv-exp-dir> <dump-dir>"
  echo "e.g.: $0 data/train exp/align/train/words.ctm exp/dv dump/train"
  echo "Options: --tolerance <frames> --pause-threshold <s>"
  exit 1
fi
data=$1
words=$2
dv=$3/dv_model.npz
dir=$4
for f in "$data/feats.scp" "$data/phones.ctm" "$data/text" "$data/frame_rate" "$words"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
dv_model=none
[ -f "$dv" ] && dv_model=$dv
inputs=("$data/feats.scp" "$data/phones.ctm" "$data/text" "$words")
[ -f "$data/dv.ctm" ] && inputs+=("$data/dv.ctm")
if utils/up_to_date.sh "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dump_features dump --tolerance "$tolerance" --pause-threshold "$pause_threshold" \
  "$data" "$words" "$dv_model" "$dir" 2>&1 | tee "$dir/log/dump.log"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/utt2num_frames" "$dir/bad"
touch "$dir/.done"

#!/usr/bin/env bash
# Stage 7: feature archives of one data dir: compact inputs (unit ids and numerics per frame, from
# which the unit windows, contexts and acoustic classes are expanded at training time) built from
# stage 6's labels alone, and, with --outputs true, the outputs (the AAM vector of <data>/feats.scp
# with deltas and delta-deltas), as ark/scp in <dump-dir>. With outputs, streams are length-checked
# against each other (--tolerance-ms; utterances beyond it are named and dropped, 95% rule) and
# the frames are the AAM stream's. Without (--outputs false, or a data dir with no feats.scp: an
# utterance nobody filmed), the frames are the labels' and nothing of the video is opened.
set -euo pipefail

tolerance_ms=50    # how far two streams of an utterance may differ in length (5 frames at 100 fps)
min_fraction=0.95
outputs=auto       # true | false | auto (true where <data>/feats.scp exists)
frame_rate=        # frame rate of the inputs (default: <dv-exp-dir>/frame_rate, the modelling rate stage 4
                   # learnt the DVs at); with outputs, <data>/frame_rate must be the same

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <label-dir> <dv-exp-dir> <dump-dir>"
  echo "e.g.: $0 data/train exp/labels/train exp/dv dump/train"
  echo "Options: --tolerance-ms <ms> --outputs true|false|auto --frame-rate <fps>"
  exit 1
fi
data=$1
labels=$2
dv=$3/dv_model.npz
dir=$4
if [ -z "$frame_rate" ]; then
  [ -f "$3/frame_rate" ] || { echo "$0: expected file $3/frame_rate to exist (stage 4 writes it), or give --frame-rate" >&2; exit 1; }
  frame_rate=$(cat "$3/frame_rate")
fi
if [ "$outputs" = auto ]; then
  outputs=false
  [ -f "$data/feats.scp" ] && outputs=true
fi
for f in "$data/utt2spk" "$labels/labels.scp" "$labels/.done"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$labels/.done")
source=none
if [ "$outputs" = true ]; then
  for f in "$data/feats.scp" "$data/frame_rate"; do
    [ -f "$f" ] || { echo "$0: expected file $f to exist (or --outputs false)" >&2; exit 1; }
  done
  inputs+=("$data/feats.scp")
  source=$data
fi
rate=$frame_rate   # the inputs' rate, which the AAM stream's (<data>/frame_rate, checked by the tool) must equal
tolerance=$(awk -v ms="$tolerance_ms" -v r="$rate" 'BEGIN { printf "%d", ms * r / 1000 + 0.5 }')  # frames
dv_model=none
[ -f "$dv" ] && dv_model=$dv && inputs+=("$dv")
. utils/lock.sh "$dir"
options="outputs=$outputs tolerance=$tolerance frame_rate=$frame_rate"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dump_features dump --tolerance "$tolerance" --frame-rate "$rate" "$labels" "$source" \
  "$dv_model" "$dir" 2>&1 | tee "$dir/log/dump.log"
echo "$outputs" | utils/atomic_write.sh "$dir/outputs"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/utt2num_frames" "$dir/bad"
outs=(--output "$dir/ids.scp" --output "$dir/numerics.scp" --output "$dir/utt2num_frames" --output "$dir/frame_rate")
[ "$outputs" = true ] && outs+=(--output "$dir/outputs.scp")
utils/mark_done.sh --per-utterance --options "$options" "${outs[@]}" "$dir/.done" "${inputs[@]}"

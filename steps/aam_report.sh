#!/usr/bin/env bash
# Report on the AAM for a tracked data dir: tracking accuracy against dlib (normalised by the
# inter-ocular distance), the reconstruction ceiling (PSNR, SSIM, CIEDE2000 in the mouth region),
# a PNG strip and a side-by-side mp4. Writes <out>/RESULTS.md and JSON files.
set -euo pipefail

every=5   # compare every n-th frame with dlib

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <aam-model-dir> <track-dir> <out-dir>"
  echo "e.g.: $0 data/test exp/aam/model exp/aam/track/test exp/aam/report/test"
  echo "Options: --every <n>"
  exit 1
fi
data=$1
model=$2/aam.npz
track=$3
dir=$4
for f in "$data/video.scp" "$model" "$track/.done"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir"
inputs=("$model" "$track/.done")
extra=()
if [ -f "$data/phones.ctm" ]; then  # the articulation at phone centres
  inputs+=("$data/phones.ctm")
  extra+=(--phones-ctm "$data/phones.ctm")
fi
if up_to_date --options "$every" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.aam_report --every "$every" "${extra[@]}" "$model" "$data" "$track" "$dir" 2>&1 | tee "$dir/log/report.log"
utils/mark_done.sh --options "$every" --output "$dir/RESULTS.md" "$dir/.done" "${inputs[@]}"

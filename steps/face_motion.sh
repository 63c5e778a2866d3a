#!/usr/bin/env bash
# Stage 2: the speaker's head motion and blinks, learnt from dlib's points on a seeded subset of the
# training videos, and the speaker's outline on the AAM's background (src/vsynth/aam/face_motion.py):
# <dir>/face_motion.json and the speaker's shut eyes mapped onto the background,
# <dir>/face_motion_shut_eyes.png. steps/render.sh --face-motion lays them over the videos it renders.
set -euo pipefail

max_videos=100   # training videos read
nj=2             # processes reading them
seed=0           # seed of the subset and of every rendered video's motion

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <train-data-dir> <aam-model-dir> <dir>"
  echo "e.g.: $0 data/train exp/aam/model exp/aam/face_motion"
  echo "Options: --max-videos <n> --seed <n> --nj <n>"
  exit 1
fi
data=$1
model=$2
dir=$3
for f in "$data/video.scp" "$model/background.png" "$model/background.json"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$data/video.scp" "$model/background.png" "$model/background.json")
options="max_videos=$max_videos seed=$seed"
. utils/lock.sh "$dir"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.face_motion --nj "$nj" --max-videos "$max_videos" --seed "$seed" "$data/video.scp" "$model" \
  "$dir/face_motion.json" 2>&1 | tee "$dir/log/face_motion.log"
utils/mark_done.sh --options "$options" --output "$dir/face_motion.json" "$dir/.done" "${inputs[@]}"

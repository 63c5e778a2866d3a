#!/usr/bin/env bash
# Stage 2: AAM landmark bootstrap and model building.
# Chooses diverse training frames (k-means on mouth thumbnails), landmarks them with dlib (68 -> 34
# points, conf/landmarks.txt) unless .pts files are already in <exp>/landmarks (hand-made ones, or
# those a corpus ships, given with --annotations, take precedence), then builds the AAM:
# <exp>/model/{aam.npz,aam.json,montage.png}, and the speaker background that rendering without the
# utterance's video paints into: <exp>/model/background.{png,json} (the most neutral annotated frame).
set -euo pipefail

aam_config=conf/aam.yaml
annotations=      # a dir of <utt>_<frame>.pts files to use as the annotations (e.g. the synthetic corpus')

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <train-data-dir> <exp-dir>"
  echo "e.g.: $0 data/train exp/aam"
  echo "Options: --aam-config <yaml> --annotations <pts-dir>"
  exit 1
fi
data=$1
dir=$2
for f in "$data/video.scp" "$aam_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --files "$aam_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
. utils/lock.sh "$dir"
inputs=("${config_files[@]}")
[ -n "$annotations" ] && inputs+=("$annotations")
# Up to date when no config changed and no video was added or changed since the build: stage 3
# drops the training videos it cannot track from video.scp, which does not invalidate the model.
if utils/up_to_date.sh "$dir/model/.done" "${inputs[@]}" && [ -f "$dir/model/video.scp" ] \
    && [ -z "$(comm -13 "$dir/model/video.scp" "$data/video.scp")" ]; then
  if [ ! -f "$dir/model/background.json" ]; then  # a model built before it had a background
    python3 -m vsynth.bin.aam_build --config "$aam_config" --background-only "$data/video.scp" "$dir/landmarks" \
      "$dir/model" 2>&1 | tee "$dir/log/background.log"
  fi
  echo "$0: $dir/model is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/model/.done"
mkdir -p "$dir/log" "$dir/landmarks"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/aam.yaml" python3 -m vsynth.bin.show_config "$aam_config"
utils/atomic_write.sh "$dir/landmarks.txt" < conf/landmarks.txt
if [ -n "$annotations" ]; then
  [ -d "$annotations" ] || { echo "$0: expected directory $annotations to exist" >&2; exit 1; }
  # Link the shipped annotations of training utterances into the landmarks dir (existing files stay).
  cut -d' ' -f1 "$data/utt2spk" | while read -r utt; do
    for p in "$annotations/${utt}"_*.pts; do
      [ -e "$p" ] || continue
      [ -e "$dir/landmarks/$(basename "$p")" ] || ln -s "$(cd "$(dirname "$p")" && pwd)/$(basename "$p")" "$dir/landmarks/"
    done
  done
fi
python3 -m vsynth.bin.aam_build --config "$aam_config" "$data/video.scp" "$dir/landmarks" "$dir/model" \
  2>&1 | tee "$dir/log/build.log"
utils/atomic_write.sh "$dir/model/video.scp" < "$data/video.scp"  # what the model was built from (sorted, C order)
utils/mark_done.sh --output "$dir/model/aam.npz" --output "$dir/model/background.json" --output "$dir/model/video.scp" \
  "$dir/model/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 2: AAM landmark bootstrap and model building.
# Chooses diverse training frames (k-means on mouth thumbnails), landmarks them with dlib (68 -> 34
# points, conf/landmarks.txt) unless .pts files are already in <exp>/landmarks (hand-made ones, or
# those a corpus ships, given with --annotations, take precedence), then builds the AAM:
# <exp>/model/{aam.npz,aam.json,montage.png}, and the speaker background that rendering without the
# utterance's video paints into: <exp>/model/background.{png,json} (the most neutral annotated frame).
# Landmark review (src/vsynth/aam/review.py): --overrides <dir> of <utt>_<frame>.pts files (68 iBUG
# or 34 points) replace or add training landmarks (adding, changing or removing one rebuilds the
# model); <exp>/review/landmarks.png is a contact sheet of every annotated frame, and
# <exp>/review/disagreements.{txt,png} lists the frames where the AAM fitted from dlib's points ends
# more than --review-threshold of the inter-ocular distance from them.
set -euo pipefail

aam_config=conf/aam.yaml
annotations=      # a dir of <utt>_<frame>.pts files to use as the annotations (e.g. the synthetic corpus')
overrides=        # a dir of <utt>_<frame>.pts files that replace or add annotations (the user's own)
review_threshold=0.05   # disagreements listed above this share of the inter-ocular distance

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <train-data-dir> <exp-dir>"
  echo "e.g.: $0 data/train exp/aam"
  echo "Options: --aam-config <yaml> --annotations <pts-dir> --overrides <pts-dir> --review-threshold <f>"
  exit 1
fi
data=$1
dir=$2
for f in "$data/video.scp" "$aam_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate aam --files "$aam_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
. utils/lock.sh "$dir"
inputs=("${config_files[@]}")
[ -n "$annotations" ] && inputs+=("$annotations")
if [ -n "$overrides" ]; then
  [ -d "$overrides" ] || { echo "$0: the landmark overrides directory $overrides does not exist" >&2; exit 1; }
  inputs+=("$overrides")
fi
phones=()   # phone_frames > 0: frames at the phone centres of <train-data-dir>/phones.ctm join the model's
if [ "$(python3 -m vsynth.bin.show_config "$aam_config" | sed -n 's/^phone_frames: *//p')" != 0 ]; then
  if [ -n "$annotations" ]; then
    echo "$0: the corpus ships its annotations ($annotations): no frames are chosen, phone_frames is not used"
  else
    [ -f "$data/phones.ctm" ] || { echo "$0: phone_frames needs the phone alignment $data/phones.ctm (stage 1)" >&2; exit 1; }
    phones=(--phones "$data/phones.ctm")
    inputs+=("$data/phones.ctm")
  fi
fi
review() {  # the contact sheet and the disagreement list of the model just built (or up to date)
  if up_to_date --options "$review_threshold" "$dir/review/.done" "$dir/model/aam.npz" "$dir/landmarks"; then
    return 0
  fi
  mkdir -p "$dir/review"
  python3 -m vsynth.bin.aam_review review --config "$aam_config" --threshold "$review_threshold" \
    "$data/video.scp" "$dir/landmarks" "$dir/model" "$dir/review" 2>&1 | tee "$dir/log/review.log"
  utils/mark_done.sh --options "$review_threshold" --output "$dir/review/landmarks.png" \
    --output "$dir/review/disagreements.txt" "$dir/review/.done" "$dir/model/aam.npz" "$dir/landmarks"
}
# Up to date when no config changed and no video was added or changed since the build: stage 3
# drops the training videos it cannot track from video.scp, which does not invalidate the model.
if up_to_date "$dir/model/.done" "${inputs[@]}" && [ -f "$dir/model/video.scp" ] \
    && [ -z "$(comm -13 "$dir/model/video.scp" "$data/video.scp")" ]; then
  if [ ! -f "$dir/model/background.json" ]; then  # a model built before it had a background
    python3 -m vsynth.bin.aam_build --config "$aam_config" --background-only "$data/video.scp" "$dir/landmarks" \
      "$dir/model" 2>&1 | tee "$dir/log/background.log"
  fi
  review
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
python3 -m vsynth.bin.aam_review overrides --overrides "$overrides" "$data/video.scp" "$dir/landmarks" \
  2>&1 | tee "$dir/log/overrides.log"
python3 -m vsynth.bin.aam_build --config "$aam_config" "${phones[@]}" "$data/video.scp" "$dir/landmarks" "$dir/model" \
  2>&1 | tee "$dir/log/build.log"
utils/atomic_write.sh "$dir/model/video.scp" < "$data/video.scp"  # what the model was built from (sorted, C order)
utils/mark_done.sh --output "$dir/model/aam.npz" --output "$dir/model/background.json" --output "$dir/model/video.scp" \
  "$dir/model/.done" "${inputs[@]}"
review

#!/usr/bin/env bash
# Stage 3: AAM tracking of every frame of a data dir's videos, resampled to the modelling rate
# (conf/aam.yaml's frame_rate, 100 fps shipped).
# Writes <exp>/{feats,landmarks,pose}.scp (ark/scp through kaldiio) and, into the data dir,
# feats.scp (the AAM vectors), utt2num_frames and frame_rate. Utterances whose video cannot be
# decoded, or that show no face, are named and dropped; the stage fails under 95%.
# A killed run resumes: each utterance's track is kept as soon as it is done.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
aam_config=conf/aam.yaml
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <data-dir> <aam-model-dir> <exp-dir>"
  echo "e.g.: $0 --nj 4 data/test exp/aam/model exp/aam/track/test"
  echo "Options: --nj <n> --cmd <cmd> --aam-config <yaml> --min-fraction <f>"
  exit 1
fi
data=$1
model=$2/aam.npz
dir=$3
for f in "$data/video.scp" "$model" "$aam_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate aam --files "$aam_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
. utils/lock.sh "$dir" "$data"
inputs=("$data/video.scp" "$model" "${config_files[@]}")
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $data/feats.scp is up to date; nothing to do"
  exit 0
fi
utils/validate_data_dir.sh --check-files false "$data"
rm -f "$dir/.done"
mkdir -p "$dir/log"
num_utts=$(wc -l < "$data/utt2spk")
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
echo "$nj" > "$dir/num_jobs"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/aam.yaml" python3 -m vsynth.bin.show_config "$aam_config"
utils/split_data.sh "$data" "$nj"
sdata=$data/split$nj
# Per-utterance tracks are kept for resuming a killed run; they are only valid for the same model,
# settings and split, so any change clears them (and each track also records the video it was made
# from: its path, size and modification time; another file under the same id is tracked afresh).
# The reliability thresholds (bad_*) judge the tracks after the fact, and the modelling rate
# (frame_rate) only resamples them (they are at the video's rate): changing those keeps the tracks.
key=$( { sha256sum < "$model"; grep -vE '^(bad_error|bad_sigma|max_bad_share|frame_rate):' "$dir/aam.yaml"
  echo "nj=$nj"; } | sha256sum | cut -d' ' -f1)
if [ ! -f "$dir/cache_key" ] || [ "$(cat "$dir/cache_key")" != "$key" ]; then
  rm -rf "$dir"/job.*
  echo "$key" | utils/atomic_write.sh "$dir/cache_key"
fi

$cmd JOB=1:"$nj" "$dir/log/track.JOB.log" \
  python3 -m vsynth.bin.aam_track --config "$aam_config" "$model" "$sdata/JOB/video.scp" "$dir/job.JOB"

# Jobs hold contiguous runs of the sorted utterances: concatenating in job order stays sorted.
for name in feats.scp landmarks.scp pose.scp utt2num_frames reinits bridged bad; do
  parts=()
  for n in $(seq "$nj"); do parts+=("$dir/job.$n/$name"); done
  utils/atomic_write.sh "$dir/$name.all" cat "${parts[@]}"
done
# What the scps (and the data dir's feats.scp) point at: hard links to this run's archives under
# archives/<their digest>, never job.*/*.ark, which a later run writes anew: an interrupted rerun
# leaves the old scps pointing at the old bytes, and a finished one removes the old links.
gen=$(cat "$dir"/job.*/{feats,landmarks,pose}.ark | sha256sum | cut -c1-16)
mkdir -p "$dir/archives/$gen"
for name in feats landmarks pose; do
  for n in $(seq "$nj"); do ln -f "$dir/job.$n/$name.ark" "$dir/archives/$gen/$name.$n.ark"; done
done
for name in feats.scp landmarks.scp pose.scp utt2num_frames reinits bridged bad; do
  if [[ $name == *.scp ]]; then
    sed -E "s#/job\.([0-9]+)/(feats|landmarks|pose)\.ark:([0-9]+)\$#/archives/$gen/\2.\1.ark:\3#" "$dir/$name.all" \
      | utils/atomic_write.sh "$dir/$name"
  else
    utils/atomic_write.sh "$dir/$name" < "$dir/$name.all"
  fi
  rm -f "$dir/$name.all"
done
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/utt2num_frames" "$dir/bad"
echo "$0: $(awk '{s += $2} END {print s + 0}' "$dir/reinits") re-initialisations over $(wc -l < "$dir/reinits") utterances;" \
  "$(awk '{s += $2} END {print s + 0}' "$dir/bridged") badly fitting frames bridged by interpolation"

utils/atomic_write.sh "$data/feats.scp" < "$dir/feats.scp"
utils/atomic_write.sh "$data/utt2num_frames" < "$dir/utt2num_frames"
utils/atomic_write.sh "$data/frame_rate" python3 -c \
  "import sys; from vsynth.aam.config import load_aam_config; print(load_aam_config(sys.argv[1]).frame_rate)" "$aam_config"
utils/atomic_write.sh "$data/feat_dim" python3 -c \
  "import sys; from vsynth.aam.model import AAM; print(AAM.load(sys.argv[1]).dim)" "$model"
utils/fix_data_dir.sh --recorded-by "stage ${VSYNTH_STAGE:-?} ($0)" "$data"
utils/validate_data_dir.sh "$data"
utils/mark_done.sh --per-utterance --output "$data/feats.scp" --output "$data/frame_rate" --output "$data/feat_dim" \
  --output "$data/utt2num_frames" --output "$dir/landmarks.scp" "$dir/.done" "${inputs[@]}"
find "$dir/archives" -mindepth 1 -maxdepth 1 ! -name "$gen" -exec rm -rf {} +

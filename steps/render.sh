#!/usr/bin/env bash
# Render AAM feature streams (synthesised or tracked feats.scp, at the rate of the frame_rate beside
# it: utils/stream_rate.sh) with the AAM renderer
# over the speaker background stored with the model (stage 2): <out>/<utt>.mp4, H.264, with the
# audio of <data>/audio.scp (else <data>/wav.scp) muxed where present. No utterance's video is opened, unless
# --side-by-side true puts the real one (<data>/video.scp) on the left for comparison. Runs over nj jobs.
set -euo pipefail

nj=2
cmd=utils/run_local.sh
side_by_side=false
caption=synthesis
face_motion=      # the speaker's head motion and blinks (steps/face_motion.sh's face_motion.json) laid over the renders

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <feats-scp> <aam-model-dir> <out-dir>"
  echo "e.g.: $0 data/test exp/dnn_PHDV_matched/synth/test/feats.scp exp/aam/model exp/results/video"
  echo "Options: --nj <n> --cmd <cmd> --side-by-side true|false --caption <text> --face-motion <json>"
  exit 1
fi
data=$1
feats=$2
model=$3
dir=$4
for f in "$feats" "$model/aam.npz" "$model/background.json"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$feats" "$model/aam.npz" "$model/background.json")
extra=()
if [ "$side_by_side" = true ]; then
  [ -f "$data/video.scp" ] || { echo "$0: --side-by-side true needs $data/video.scp" >&2; exit 1; }
  extra+=(--video-scp "$data/video.scp")
  inputs+=("$data/video.scp")
fi
# The audio muxed: <data>/audio.scp (the recordings as given: their own rate and channels) where
# present, else <data>/wav.scp.
if [ -n "$face_motion" ]; then
  [ -f "$face_motion" ] || { echo "$0: expected file $face_motion to exist" >&2; exit 1; }
  extra+=(--face-motion "$face_motion")
  inputs+=("$face_motion")
  shut=${face_motion%.json}_shut_eyes.png
  [ -f "$shut" ] && inputs+=("$shut")
fi
audio=$data/audio.scp
[ -f "$audio" ] || audio=$data/wav.scp
[ -f "$audio" ] && extra+=(--wav-scp "$audio") && inputs+=("$audio")
. utils/lock.sh "$dir"
options="$side_by_side $caption${face_motion:+ $face_motion}"   # a still head: the options of before
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
num_utts=$(wc -l < "$feats")
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
for n in $(seq "$nj"); do
  awk -v n="$n" -v nj="$nj" -v total="$num_utts" \
    'NR > int((n - 1) * total / nj) && NR <= int(n * total / nj)' "$feats" > "$dir/log/feats.$n.scp"
done
rate=$(utils/stream_rate.sh "$feats")  # the split lists below lie apart from the stream's frame_rate
$cmd JOB=1:"$nj" "$dir/log/render.JOB.log" \
  python3 -m vsynth.bin.render_video --feats-rate "$rate" --caption "$caption" "${extra[@]}" "$model" \
    "$dir/log/feats.JOB.scp" "$dir"
echo "$0: $(find "$dir" -maxdepth 1 -name '*.mp4' | wc -l) videos in $dir"
outs=()
while read -r utt _; do outs+=(--output "$dir/$utt.mp4"); done < "$feats"
utils/mark_done.sh --per-utterance --options "$options" "${outs[@]}" "$dir/.done" "${inputs[@]}"

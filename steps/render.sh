#!/usr/bin/env bash
# Render AAM feature streams (e.g. tracked or synthesised feats.scp at 100 fps) into the speaker's
# videos with the AAM renderer: <out>/<utt>.mp4, side by side with the real video when asked,
# audio muxed from the data dir's wav.scp where present. Runs over nj jobs.
set -euo pipefail

nj=2
cmd=utils/run_local.sh
side_by_side=true
caption=synthesis
pose_scp=        # tracked poses at the feature rate (default: <data>/../ none -> the model's mean pose)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <data-dir> <feats-scp> <aam-model-dir> <out-dir>"
  echo "e.g.: $0 --pose-scp exp/aam/track/test/pose.scp data/test data/test/feats.scp exp/aam/model exp/aam/video/test"
  echo "Options: --nj <n> --cmd <cmd> --side-by-side true|false --caption <text> --pose-scp <scp>"
  exit 1
fi
data=$1
feats=$2
model=$3/aam.npz
dir=$4
for f in "$data/video.scp" "$feats" "$model"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
if utils/up_to_date.sh "$dir/.done" "$feats" "$model" "$data/video.scp"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
num_utts=$(wc -l < "$feats")
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
for n in $(seq "$nj"); do
  awk -v n="$n" -v nj="$nj" -v total="$num_utts" \
    'NR > int((n - 1) * total / nj) && NR <= int(n * total / nj)' "$feats" > "$dir/log/feats.$n.scp"
done
extra=()
[ -n "$pose_scp" ] && extra+=(--pose-scp "$pose_scp")
[ -f "$data/wav.scp" ] && extra+=(--wav-scp "$data/wav.scp")
$cmd JOB=1:"$nj" "$dir/log/render.JOB.log" \
  python3 -m vsynth.bin.render_video --side-by-side "$side_by_side" --caption "$caption" "${extra[@]}" \
    "$model" "$dir/log/feats.JOB.scp" "$data/video.scp" "$dir"
echo "$0: $(find "$dir" -maxdepth 1 -name '*.mp4' | wc -l) videos in $dir"
touch "$dir/.done"

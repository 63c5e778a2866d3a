#!/usr/bin/env bash
# Warp synthesised AAM streams made with predicted phone timings onto a reference data dir's time axis,
# piecewise linearly through the phone boundaries (src/vsynth/duration/warp.py), so that stage 12 can
# score them frame by frame. Reads only the reference's timings (phones.ctm) and its frame counts.
set -euo pipefail

anchors=phones   # phones: through every matched phone boundary; ends: one linear stretch

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [--anchors phones|ends] <ref-data-dir> <hyp-phones.ctm> <synth-feats.scp> <out-dir>"
  echo "e.g.: $0 data/test exp/tts/test/align/phones.ctm exp/dnn_D/synth/test_text/feats.scp exp/dnn_D/synth/test_text_warped"
  exit 1
fi
ref=$1
hyp=$2
feats=$3
dir=$4
for f in "$ref/phones.ctm" "$ref/feats.scp" "$hyp" "$feats"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir"
inputs=("$ref/phones.ctm" "$ref/feats.scp" "$hyp" "$feats")
if up_to_date --options "$anchors" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.warp_feats --anchors "$anchors" "$hyp" "$ref/phones.ctm" "$ref/feats.scp" "$feats" "$dir" 2>&1 | tee "$dir/log/warp.log"
utils/mark_done.sh --per-utterance --options "$anchors" --output "$dir/feats.scp" "$dir/.done" "${inputs[@]}"

#!/usr/bin/env bash
# The window study of issue 14 (the seed's section 2.1: K = 33 frames at 100 fps, "which preliminary
# tests have established is a satisfactory value"): the phonetic and DV window context of K = 11, 33
# and 55 frames at 100 fps (--windows in ms each side of the frame: 50, 160, 270), each system
# trained afresh on the dumps of ./run.sh (the windows are expanded from the compact archives when
# the frames are loaded, so nothing is dumped again) and scored on dev and on test. The systems are
# the no-video ones: PH, and PHDV on predicted DVs (trained and tested on them, "matched").
# Choose on dev; test is reported beside it. Writes exp/studies/window/{RESULTS.md,window.png,
# results.json} and one network per system and window under it.
#   local/study_window.sh [--nj 2] [--windows "50 160 270"] [--systems "D PHDV"]
#                         [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
windows="50 160 270"  # ms each side: K = 2 * round(ms / 10) + 1 = 11, 33, 55 frames at 100 fps
systems="D PHDV"     # a system with DV inputs is trained and tested on predicted DVs (dump_dvpred)
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/window
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in dump/stats.npz dump/train/ids.scp exp/dv/dv_model.npz data/dev/feats.scp data/test/feats.scp "$dnn_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
mkdir -p "$dir/log"
rate=$(cat dump/train/frame_rate)
# One line per network, as local/study_networks.sh reads them.
: > "$dir/networks.list"
for w in $windows; do
  conf=$dir/conf/w$w
  mkdir -p "$conf"
  for s in $systems; do
    [ -f "conf/features/$s.yaml" ] || { echo "$0: no feature system conf/features/$s.yaml" >&2; exit 1; }
    # The shipped system with its window changed (a system without window_ms gets one).
    { grep -v '^window_ms:' "conf/features/$s.yaml"; echo "window_ms: $w"; } | utils/atomic_write.sh "$conf/$s.yaml"
    d=dump
    [ "$(python3 -m vsynth.bin.uses_dvs "$conf/$s.yaml")" = true ] && d=dump_dvpred
    [ -f "$d/stats.npz" ] || { echo "$0: $s needs $d (./run.sh stages 5 and 7)" >&2; exit 1; }
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$d" "$conf" exp/dv "$dir/dnn_${s}_w$w" "${s}_w$w" "$w" >> "$dir/networks.list"
  done
done
echo "$0: $(wc -l < "$dir/networks.list") networks ($systems at windows of $windows ms, $rate fps) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report window --frame-rate "$rate" "$dir/networks.list" \
  "$dnn_conf" "$dir"

#!/usr/bin/env bash
# Stage 11: render the test set of the best-scoring system (highest mean correlation among the
# given systems' <results>/<system>.json) side by side with the real video, with steps/render.sh,
# and a contact sheet of the videos: <results>/video/*.mp4, <results>/contact_sheet.png.
set -euo pipefail

nj=2
suffix=          # exp dirs are exp/dnn_<system><suffix>

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -lt 4 ]; then
  echo "Usage: $0 [options] <data-dir> <aam-exp-dir> <results-dir> <system> ..."
  echo "e.g.: $0 data/test exp/aam exp/results A B PHDV"
  echo "Options: --nj <n> --suffix <exp-dir suffix>"
  exit 1
fi
data=$1
aam=$2
results=$3
shift 3
best=$(python3 -m vsynth.bin.best_system "$results" "$@")
echo "$0: the best system is $best"
steps/render.sh --nj "$nj" --caption "DNN $best" --pose-scp "$aam/track/$(basename "$data")/pose.scp" \
  "$data" "exp/dnn_$best$suffix/synth/$(basename "$data")/feats.scp" "$aam/model" "$results/video"
if [ "$results/contact_sheet.png" -nt "$results/video/.done" ]; then
  echo "$0: $results/contact_sheet.png is up to date"
else
  python3 -m vsynth.bin.contact_sheet "$results/video" "$results/contact_sheet.png"
fi

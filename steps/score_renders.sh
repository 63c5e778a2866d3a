#!/usr/bin/env bash
# Stage 13: dlib on the real test videos and on each rendered system's (src/vsynth/scoring/renders.py):
# the mouth points' distance from the real frame's (% IOD; beside the rendered reconstruction of the
# real track, the renderer's ceiling), the inner-lip gap's 95th percentile, blinks a minute and head
# motion, rendered against real: <out>/{RESULTS.md,renders.json}. Each <video-dir> is a finished
# steps/render.sh dir (its .done), side by side or not.
set -euo pipefail

nj=2
ceiling=          # the name of the reconstruction's row

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 3 ]; then
  echo "Usage: $0 [options] <data-dir> <out-dir> <name>=<video-dir> ..."
  echo "e.g.: $0 --ceiling reconstruction data/test exp/results/renders reconstruction=exp/aam/report/test/video \\"
  echo "        D_blstm_mge=exp/results/video HSMM=exp/hsmm/video"
  echo "Options: --nj <n> --ceiling <name>"
  exit 1
fi
data=$1
dir=$2
shift 2
inputs=("$data/video.scp")
for item in "$@"; do
  [ -f "${item#*=}/.done" ] || { echo "$0: ${item#*=} is not a finished render (no .done)" >&2; exit 1; }
  inputs+=("${item#*=}/.done")
done
[ -f "$data/video.scp" ] || { echo "$0: expected file $data/video.scp to exist" >&2; exit 1; }
. utils/lock.sh "$dir"
options="ceiling=$ceiling $*"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.score_renders --nj "$nj" --ceiling "$ceiling" "$data/video.scp" "$dir" "$@" \
  2>&1 | tee "$dir/log/score_renders.log"
utils/mark_done.sh --options "$options" --output "$dir/RESULTS.md" --output "$dir/renders.json" "$dir/.done" "${inputs[@]}"

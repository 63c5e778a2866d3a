#!/usr/bin/env bash
# Stage 14: package the subjective A/B test (the seed's viewer test). Each system's test sentences
# are rendered by steps/render.sh with the same AAM renderer and speaker background, no caption,
# a still head (no --face-motion: the test compares lips; its RESULTS.md says so) and
# no real video beside them, with the original audio (<data-dir>/wav.scp, where the corpus has it):
# <dir>/video/<name>/<utt>.mp4. With --reference true the real recordings are re-encoded beside
# them (<dir>/video/reference) for the attention check. <dir>/test.json is the test definition: the systems, the pairs, and every
# video with its SHA-256, so a vote always refers to exactly the video that was shown.
# Serve it with: python -m vsynth.bin.abtest_serve --db <dir>/votes.sqlite <dir>/test.json
set -euo pipefail

nj=2
cmd=utils/run_local.sh
reference=true      # re-encode the real recordings for the attention check
pairs=              # comma-separated A:B pairs (default: every pair of the systems)
name="Lip animation A/B test"
seed=0              # the test's seed: each viewer's draw derives from it and their number

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 5 ]; then
  echo "Usage: $0 [options] <data-dir> <aam-model-dir> <out-dir> <name>=<feats.scp> <name>=<feats.scp> ..."
  echo "e.g.: $0 data/test exp/aam/model exp/abtest PHDV_matched=exp/dnn_PHDV_matched/synth/test/feats.scp \\"
  echo "        HSMM=exp/hsmm/synth/test/feats.scp"
  echo "Options: --nj <n> --cmd <cmd> --reference true|false --pairs <A:B,...> --name <title> --seed <n>"
  exit 1
fi
data=$1
model=$2
dir=$3
shift 3
systems=()
for item in "$@"; do
  s=${item%%=*}
  feats=${item#*=}
  [ "$s" != "$item" ] && [ -n "$s" ] || { echo "$0: expected <name>=<feats.scp>, got $item" >&2; exit 1; }
  [ "$s" != reference ] || { echo "$0: 'reference' names the real recordings; rename the system" >&2; exit 1; }
  [ -f "$feats" ] || { echo "$0: expected file $feats (system $s) to exist" >&2; exit 1; }
  steps/render.sh --nj "$nj" --cmd "$cmd" --side-by-side false --caption "$s" "$data" "$feats" "$model" "$dir/video/$s"
  systems+=("$s=$dir/video/$s")
done
inputs=()
for item in "${systems[@]}"; do inputs+=("${item#*=}/.done"); done
extra=()
if [ "$reference" = true ]; then
  [ -f "$data/video.scp" ] || { echo "$0: --reference true needs $data/video.scp (or package with --reference false)" >&2; exit 1; }
  extra+=(--video-scp "$data/video.scp")
  inputs+=("$data/video.scp")
  if [ -f "$data/wav.scp" ]; then  # the audio every rendered video has (a corpus without it is silent)
    extra+=(--wav-scp "$data/wav.scp")
    inputs+=("$data/wav.scp")
  fi
fi
[ -f "$data/text" ] && extra+=(--text "$data/text") && inputs+=("$data/text")
options="$reference|$pairs|$name|$seed|${systems[*]}"
. utils/lock.sh "$dir"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir/test.json is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
$cmd "$dir/log/package.log" \
  python3 -m vsynth.bin.abtest_package "${extra[@]}" --pairs "$pairs" --name "$name" --seed "$seed" \
    "$dir/test.json" "${systems[@]}"
grep "^abtest_package:" "$dir/log/package.log" || true
utils/mark_done.sh --options "$options" --output "$dir/test.json" "$dir/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 14: package a viewing test (--mode ab: the seed's A/B test; mos: ratings with a hidden
# reference; intelligibility: speech in noise under a face). Each system's test sentences are
# rendered by steps/render.sh with the same AAM renderer and speaker background, no caption, a
# still head (no --face-motion: the test compares lips; its RESULTS.md says so) and no real video
# beside them, with the original audio (<data-dir>/wav.scp, where the corpus has it):
# <render-dir>/<name>/<utt>.mp4 (default <dir>/video; tests of the same systems share them). Then
# every stimulus, the real recordings' (--reference true) among them, is re-encoded through one
# constant-bitrate profile (<dir>/stimuli) so that nothing but picture and sound tells them apart.
# <dir>/test.json is the test definition: its mode, the systems, and every video with its SHA-256
# and duration, so a vote always refers to exactly the video that was shown.
# Serve it with: python -m vsynth.bin.abtest_serve --db <dir>/votes.sqlite <dir>/test.json
set -euo pipefail

nj=2
cmd=utils/run_local.sh
mode=ab             # ab | mos | intelligibility
reference=true      # re-encode the real recordings (A/B's attention check; needed by the other modes)
pairs=              # A/B: comma-separated A:B pairs (default: every pair of the systems)
name="Lip animation A/B test"
seed=0              # the test's seed: each viewer's draw (and the noise) derives from it
snrs=-9,-6,-3       # intelligibility: the SNRs in dB
noise=speech-shaped # intelligibility: speech-shaped | babble
max_sentences=0     # at most this many test sentences (0: all)
render_dir=         # where the renders go (default <dir>/video)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 5 ]; then
  echo "Usage: $0 [options] <data-dir> <aam-model-dir> <out-dir> <name>=<feats.scp> <name>=<feats.scp> ..."
  echo "e.g.: $0 data/test exp/aam/model exp/abtest PHDV_matched=exp/dnn_PHDV_matched/synth/test/feats.scp \\"
  echo "        HSMM=exp/hsmm/synth/test/feats.scp"
  echo "Options: --nj <n> --cmd <cmd> --mode ab|mos|intelligibility --reference true|false --pairs <A:B,...>"
  echo "         --name <title> --seed <n> --snrs <dB,...> --noise speech-shaped|babble --max-sentences <n>"
  echo "         --render-dir <dir>"
  exit 1
fi
data=$1
model=$2
dir=$3
shift 3
render_dir=${render_dir:-$dir/video}
case $mode in ab|mos|intelligibility) ;; *) echo "$0: --mode is ab, mos or intelligibility, not $mode" >&2; exit 1 ;; esac
if [ "$mode" != ab ] && [ "$reference" != true ]; then
  echo "$0: a $mode test needs the real recordings (--reference true)" >&2; exit 1
fi
systems=()
for item in "$@"; do
  s=${item%%=*}
  feats=${item#*=}
  [ "$s" != "$item" ] && [ -n "$s" ] || { echo "$0: expected <name>=<feats.scp>, got $item" >&2; exit 1; }
  [ "$s" != reference ] || { echo "$0: 'reference' names the real recordings; rename the system" >&2; exit 1; }
  [ -f "$feats" ] || { echo "$0: expected file $feats (system $s) to exist" >&2; exit 1; }
  steps/render.sh --nj "$nj" --cmd "$cmd" --side-by-side false --caption "$s" "$data" "$feats" "$model" "$render_dir/$s"
  systems+=("$s=$render_dir/$s")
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
options="$mode|$reference|$pairs|$name|$seed|$snrs|$noise|$max_sentences|${systems[*]}"
. utils/lock.sh "$dir"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir/test.json is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
$cmd "$dir/log/package.log" \
  python3 -m vsynth.bin.abtest_package "${extra[@]}" --mode "$mode" --nj "$nj" --pairs "$pairs" --name "$name" \
    --seed "$seed" --snrs="$snrs" --noise "$noise" --max-sentences "$max_sentences" "$dir/test.json" "${systems[@]}"
grep "^abtest_package:" "$dir/log/package.log" || true
utils/mark_done.sh --options "$options" --output "$dir/test.json" "$dir/.done" "${inputs[@]}"

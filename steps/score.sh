#!/usr/bin/env bash
# Stage 10: score synthesised AAM streams against the tracked reference of a data dir
# (<data>/feats.scp): <out>/<system>.json per system, <out>/RESULTS.md (the tables of the paper's
# Tables 3 and 5) and <out>/figure1.png (one coefficient over one utterance, with phone boundaries).
set -euo pipefail

figure_systems=B,C,PHDV   # systems drawn in figure1.png
aam_dir=                  # AAM model dir (aam.npz, background.json): adds the landmark error
asr_dir=                  # recognition scores (<dir>/<mode>/score.json, stage 16) of the *_asr_<mode> systems
protocol=                 # JSON of the protocol RESULTS.md opens with (corpus, counts, network)

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -lt 3 ]; then
  echo "Usage: $0 [options] <data-dir> <out-dir> <system>=<feats.scp> ..."
  echo "e.g.: $0 data/test exp/results PH=exp/dnn_PH/synth/test/feats.scp DV=exp/dnn_DV/synth/test/feats.scp"
  echo "Options: --figure-systems <a,b,...> --aam-dir <dir> --asr-dir <dir> --protocol <json>"
  exit 1
fi
data=$1
dir=$2
shift 2
scps=()
for item in "$@"; do scps+=("${item#*=}"); done
for f in "$data/feats.scp" "$data/phones.ctm" "${scps[@]}"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
extra=()
inputs=("$data/feats.scp" "${scps[@]}")
[ -n "$aam_dir" ] && extra+=(--aam-dir "$aam_dir") && inputs+=("$aam_dir/aam.npz" "$aam_dir/background.json")
[ -n "$protocol" ] && extra+=(--protocol "$protocol") && inputs+=("$protocol")
if [ -n "$asr_dir" ]; then
  extra+=(--asr-dir "$asr_dir")
  for item in "$@"; do
    mode=${item%%=*}
    [[ "$mode" == *_asr_* ]] && inputs+=("$asr_dir/${mode##*_asr_}/score.json")
  done
fi
. utils/lock.sh "$dir"
options="figure_systems=$figure_systems systems=$*"
if utils/up_to_date.sh --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.dnn_score --phones-ctm "$data/phones.ctm" --figure-systems "$figure_systems" "${extra[@]}" \
  "$data/feats.scp" "$dir" "$@" 2>&1 | tee "$dir/log/score.log"
utils/mark_done.sh --options "$options" --output "$dir/RESULTS.md" "$dir/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 11 for an acoustic model: the AAM trajectory of each recording of <data-dir> (wav.scp; the
# AAM track's length from utt2num_frames where it has one) from its sound alone, no transcript, no
# phones (vsynth.bin.acoustic_synth). Writes <out>/feats.{ark,scp}; a finished synthesis is skipped.
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 <acoustic-exp-dir> <data-dir> <out-dir>"
  echo "e.g.: $0 exp/acoustic_blstm data/test exp/acoustic_blstm/synth/test"
  exit 1
fi
model=$1
data=$2
out=$3
for f in "$model/best.pt" "$model/acoustic.json" "$model/stats.npz" "$data/wav.scp"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$out"
inputs=("$model/best.pt" "$model/acoustic.json" "$model/stats.npz" "$data/wav.scp")
[ -f "$data/utt2num_frames" ] && inputs+=("$data/utt2num_frames")
if up_to_date "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.acoustic_synth "$model" "$data" "$out" > "$out/log/synth.log" 2>&1 \
  || { tail -n 20 "$out/log/synth.log" >&2; exit 1; }
grep "^acoustic_synth:" "$out/log/synth.log" | tail -n 2
utils/mark_done.sh --per-utterance --output "$out/feats.scp" "$out/.done" "${inputs[@]}"

#!/usr/bin/env bash
# Stage 11: the acoustic models of the table of syntheses on voices not the speaker's: eSpeak NG reading
# the test transcripts, the test recordings shifted in pitch and formants, at telephone band
# (vsynth.bin.acoustic_voices; src/vsynth/acoustic/voices.py says how each is scored). Writes
# <out>/{voices.json,RESULTS.md}, the conditions' audio and phones under <out>/audio. Stage 12 puts the
# table in RESULTS.md. A finished evaluation is skipped.
set -euo pipefail

nj=2   # conditions at once
conditions="speaker shift-0.8 shift-1.25 telephone espeak-en-us espeak-en-gb espeak-en-us+f3 espeak-en-us-p85"
aam_dir=exp/aam/model

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [--conditions \"speaker shift-0.8 ... espeak-en-us\"] [--aam-dir <dir>] <systems.tsv> <test-data-dir> <out-dir>"
  echo "e.g.: $0 exp/systems.tsv data/test exp/acoustic_voices"
  exit 1
fi
table=$1
data=$2
out=$3
for f in "$table" "$data/wav.scp" "$data/text" "$data/phones.ctm" "$data/feats.scp" "$aam_dir/aam.npz"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
listed=$(python3 -m vsynth.bin.systems select --family acoustic --columns name,model_dir "$table")
models=()
inputs=("$data/wav.scp" "$data/text" "$data/phones.ctm" "$data/feats.scp" "$aam_dir/aam.npz")
while IFS=$'\t' read -r name dir; do
  [ -n "$name" ] || continue
  [ -f "$dir/.done" ] || { echo "$0: $dir is not trained (stage 8)" >&2; exit 1; }
  models+=("$name=$dir")
  inputs+=("$dir/best.pt" "$dir/stats.npz" "$dir/acoustic.json")
done <<< "$listed"
[ ${#models[@]} -gt 0 ] || { echo "$0: $table has no acoustic model" >&2; exit 1; }
. utils/lock.sh "$out"
if up_to_date --options "$conditions" "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.acoustic_voices --nj "$nj" --conditions "$conditions" --models "${models[*]}" --aam-dir "$aam_dir" \
  "$data" "$out" > "$out/log/voices.log" 2>&1 || { tail -n 20 "$out/log/voices.log" >&2; exit 1; }
grep "^acoustic_voices:" "$out/log/voices.log"
utils/mark_done.sh --options "$conditions" --output "$out/voices.json" --output "$out/RESULTS.md" "$out/.done" "${inputs[@]}"

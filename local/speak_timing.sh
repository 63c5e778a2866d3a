#!/usr/bin/env bash
# How well eSpeak NG's speech and the mouth animated to it agree (issue 44; docs/exports.md):
# vsynth.bin.speak_timing on 20 sentences (local/speak_sentences.txt, 10 typed ones, and the first 10
# of data/test/text), each spoken by eSpeak NG, its own phone timings against stage 1's forced
# alignment of its audio, and the animated lips' closure at the aligned bilabials (beside the real
# speaker's, on data/test's tracks). With --calibrate true, first the events' lag, measured without
# the corrections on every 20th sentence of data/train/text (vsynth.speak.EVENT_LAG_S is the mean
# lag of all phones, STOP_CLOSURE_S the voiceless stops' further median lag, from these figures).
# Needs a model package (stage 15: exp/package). About a minute.
#   local/speak_timing.sh [--voices en-us,en-gb] [--package exp/package] [--calibrate false] [<out-dir>]
set -euo pipefail

voices=en-us,en-gb
package=exp/package
calibrate=false

. ./path.sh
. utils/parse_options.sh

out=${1:-exp/speak_timing}
for f in "$package/manifest.json" data/test/text data/train/text local/speak_sentences.txt; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
mkdir -p "$out/log"
if [ "$calibrate" = true ]; then
  awk 'NR % 20 == 0' data/train/text > "$out/calibration_text"
  : > "$out/no_sentences.txt"
  python3 -m vsynth.bin.speak_timing --voices "$voices" --lag-ms 0 --closure-ms 0 --by-phone --num-text 1000000 \
    --text "$out/calibration_text" \
    "$package" "$out/no_sentences.txt" "$out/calibration.json" 2>&1 | tee "$out/log/calibration.log"
fi
python3 -m vsynth.bin.speak_timing --voices "$voices" --text data/test/text --num-text 10 --reference-data data/test \
  "$package" local/speak_sentences.txt "$out/timing.json" 2>&1 | tee "$out/log/timing.log"
echo "$0: figures in $out/timing.json"

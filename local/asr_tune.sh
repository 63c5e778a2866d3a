#!/usr/bin/env bash
# The measurement behind the recogniser's defaults (local/lipsync.sh, stage 11), on the dev set:
# every recognition mode's WER, phone error rate and boundary agreement, the visual correlation of
# the best no-video system on its phones, and the lm mode's fallback threshold (the minimum mean
# word posterior under which a recording takes the phone loop's phones), swept by
# vsynth.bin.tune_fallback. Writes exp/asr/dev/tune.md. Run after ./run.sh (it uses the models of
# stages 2-9); dev only, so that the test set stays unseen.
#   local/asr_tune.sh [--nj 2] [--system PHDV_matched]
set -euo pipefail

nj=2
system=PHDV_matched
. ./path.sh
. utils/parse_options.sh

set=dev
w=exp/asr/$set
for f in "exp/dnn_$system/best.pt" "data/$set/feats.scp" "data/$set/phones.ctm"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
scores=()
for mode in lm allphone grammar words; do
  opts=(--mode "$mode" --min-confidence 0)
  case $mode in
    grammar) opts+=(--grammar local/grid/grid.jsgf) ;;
    words) opts=(--mode grammar --words local/grid/grid_words.txt) ;;
  esac
  steps/recognise.sh --nj "$nj" "${opts[@]}" --reference "data/$set" "data/$set" "$w/$mode" "$w/$mode/data"
  steps/synth_from_phones.sh --name "${set}_asr_$mode" "$w/$mode/data" "$w/$mode" "$w/$mode" "exp/dnn_$system"
  scores+=("$mode=exp/dnn_$system/synth/${set}_asr_$mode/feats.scp")
done
steps/score.sh --aam-dir exp/aam/model "data/$set" "$w/scores" "${scores[@]}"
python3 -m vsynth.bin.tune_fallback "$w/lm/recognition.tsv" "$w/scores/lm.json" "$w/scores/allphone.json" \
  "$w/fallback.md"
{
  echo "# Recognition modes on the $set set ($(wc -l < "data/$set/wav.scp") recordings), system $system"
  echo
  echo "| mode | WER | PER | boundary MAD (ms) | within 40 ms | phones matched | RTF | correlation |"
  echo "|---|---|---|---|---|---|---|---|"
  for mode in lm allphone grammar words; do
    python3 - "$w/$mode/score.json" "$w/scores/$mode.json" "$mode" <<'PY'
import json, sys
r, s = (json.load(open(p)) for p in sys.argv[1:3])
wer = "-" if r["wer"] is None else f"{100 * r['wer']['rate']:.1f}%"
b = r["boundaries"]
print(f"| {sys.argv[3]} | {wer} | {100 * r['per']['rate']:.1f}% | {b['mean_abs_diff_ms']:.1f} | "
      f"{100 * b['within_tolerance']:.1f}% | {100 * b['matched_share']:.1f}% | {r.get('rtf', float('nan')):.3f} | "
      f"{s['correlation']['mean']:.3f} |")
PY
  done
  echo
  echo "## The lm mode's fallback threshold"
  echo
  cat "$w/fallback.md"
} > "$w/tune.md"
cat "$w/tune.md"

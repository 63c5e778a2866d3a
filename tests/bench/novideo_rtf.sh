#!/usr/bin/env bash
# Benchmark (not a test): the no-video path from phone-only labels to mp4 on one core, per step and
# as a real-time factor (wall time over seconds of speech), on the test set of a finished run:
# predicted DVs (stage 5), labels with them (stage 6), inputs (stage 7), DNN + MLPG (stage 9),
# rendering over the speaker background. Everything runs pinned to one CPU (taskset) with one thread.
#   tests/bench/novideo_rtf.sh [system] [num-utts]     (default: PHDV_matched, 20)
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
system=${1:-PHDV_matched}
num_utts=${2:-20}
for f in exp/labels_ph/test/.done exp/dvpred/predictor.pt "exp/dnn_$system/best.pt" exp/aam/model/background.json; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
work=$(mktemp -d exp/bench_novideo.XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
pin=(taskset -c 0)
command -v taskset > /dev/null || pin=()
d=$work/data
mkdir -p "$d"
head -n "$num_utts" data/test/utt2spk > "$d/utt2spk"
for f in text phones.ctm words.ctm; do  # only text and timings: no video, no AAM track
  awk 'NR == FNR { keep[$1] = 1; next } $1 in keep' "$d/utt2spk" "data/test/$f" > "$d/$f"
done
utils/utt2spk_to_spk2utt.sh "$d/utt2spk" > "$d/spk2utt"
words=exp/align/test
seconds=$(awk '{ e = $3 + $4; if (e > end[$1]) end[$1] = e } END { for (u in end) s += end[u]; print s }' "$d/phones.ctm")
step() {
  local name=$1
  shift
  local start=$EPOCHREALTIME
  "${pin[@]}" "$@" > "$work/$name.log" 2>&1 || { cat "$work/$name.log" >&2; exit 1; }
  python3 -c "import sys; t = float(sys.argv[2]) - float(sys.argv[1]); print(f'{sys.argv[3]:<28} {t:7.2f} s')" \
    "$start" "$EPOCHREALTIME" "$name" | tee -a "$work/times"
}
echo "$num_utts utterances, $seconds s of speech, system $system, one core"
total_start=$EPOCHREALTIME
step "labels (phones only)" steps/make_labels.sh --dv-ctm none "$d" "$words" "$work/labels_ph"
step "DV prediction" steps/predict_dvs.sh "$work/labels_ph" exp/dvpred "$work/dvpred"
step "labels with DVs" steps/make_labels.sh --dv-ctm "$work/dvpred/dv.ctm" "$d" "$words" "$work/labels"
step "inputs (stage 7)" steps/dump_features.sh --outputs false "$d" "$work/labels" exp/dv "$work/dump/set"
step "DNN + MLPG (stage 9)" steps/synth_dnn.sh --name "bench_$(basename "$work")" "exp/dnn_$system" "$work/dump" set exp/dv
step "render (mp4)" steps/render.sh --nj 1 "$d" "exp/dnn_$system/synth/bench_$(basename "$work")/feats.scp" \
  exp/aam/model "$work/video"
rm -rf "exp/dnn_$system/synth/bench_$(basename "$work")"
python3 -c "import sys; t = float(sys.argv[2]) - float(sys.argv[1]); s = float(sys.argv[3]); print(f'total {t:.1f} s for {s:.1f} s of speech: real-time factor {t / s:.2f} on one core')" \
  "$total_start" "$EPOCHREALTIME" "$seconds"

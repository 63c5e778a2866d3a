#!/usr/bin/env bash
# Benchmark (not a test): text to AAM trajectory and text to mp4 on one core, per step and as real-time
# factors (wall time over seconds of synthesised speech), through local/animate.sh's steps on the
# sentences of a file (default: the test set's text, ids kept) with a finished run's models.
# Everything runs pinned to one CPU (taskset) with one thread.
#   tests/bench/text_rtf.sh [system] [sentences-file]     (default: PHDV_matched, data/test/text)
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
system=${1:-PHDV_matched}
sentences=${2:-data/test/text}
for f in exp/g2p/g2p.npz exp/duration/duration.pt exp/dvpred/predictor.pt "exp/dnn_$system/best.pt" \
  exp/aam/model/background.json "$sentences"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
work=$(mktemp -d exp/bench_text.XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
pin=(taskset -c 0)
command -v taskset > /dev/null || pin=()
ids=false
[ "$sentences" = data/test/text ] && ids=true
speaker=$(cut -d' ' -f1 data/train/spk2utt | head -n 1)
d=$work/data
step() {
  local name=$1
  shift
  local start=$EPOCHREALTIME
  "${pin[@]}" "$@" > "$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
  python3 -c "import sys; t = float(sys.argv[2]) - float(sys.argv[1]); print(f'{sys.argv[3]:<28} {t:7.2f} s')" \
    "$start" "$EPOCHREALTIME" "$name"
}
rtf() { python3 -c "import sys; t = float(sys.argv[2]) - float(sys.argv[1]); s = float(sys.argv[3]); print(f'{sys.argv[4]}: {t:.1f} s for {s:.1f} s of speech, real-time factor {t / s:.2f} on one core')" "$@"; }
total_start=$EPOCHREALTIME
step "text front end" steps/text_frontend.sh --ids "$ids" --prefix "$speaker-bench" "$sentences" "$speaker" "$d"
step "durations" steps/time_text.sh "$d" exp/duration "$work/align"
step "labels (phones only)" steps/make_labels.sh --dv-ctm none "$d" "$work/align" "$work/labels_ph"
features=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["features"])' "exp/dnn_$system/input.json")
labels=$work/labels_ph
if [ "$(python3 -m vsynth.bin.uses_dvs "conf/features/$features.yaml")" = true ]; then
  step "DV prediction" steps/predict_dvs.sh "$work/labels_ph" exp/dvpred "$work/dvpred"
  step "labels with DVs" steps/make_labels.sh --dv-ctm "$work/dvpred/dv.ctm" "$d" "$work/align" "$work/labels"
  labels=$work/labels
fi
step "inputs (stage 7)" steps/dump_features.sh --outputs false "$d" "$labels" exp/dv "$work/dump/set"
step "DNN + MLPG (stage 9)" steps/synth_dnn.sh --out-dir "$work/synth" "exp/dnn_$system" "$work/dump" set exp/dv
trajectory_end=$EPOCHREALTIME
step "render (mp4)" steps/render.sh --nj 1 "$d" "$work/synth/feats.scp" exp/aam/model "$work/video"
end=$EPOCHREALTIME
seconds=$(awk '{ e = $3 + $4; if (e > end[$1]) end[$1] = e } END { for (u in end) s += end[u]; print s }' "$d/phones.ctm")
echo "$(wc -l < "$d/text") sentences, system $system"
rtf "$total_start" "$trajectory_end" "$seconds" "text -> AAM trajectory"
rtf "$total_start" "$end" "$seconds" "text -> mp4"

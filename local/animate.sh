#!/usr/bin/env bash
# Animate an utterance nobody filmed: given its audio and transcript, an mp4 of the speaker saying
# it, with the audio muxed. The same stage code as the recipe, on a data dir that holds only text
# and wav.scp: phone timings by forced alignment (stage 1), phone-only labels (stage 5), DVs
# predicted from the phones (stage 12), labels with those DVs (stage 5), inputs from the labels
# (stage 6, no outputs), the DNN (stage 9) and the renderer over the speaker background. Run
# ./run.sh first: it builds the models this uses (exp/aam/model, exp/dv, exp/dvpred, exp/dnn_*).
#   local/animate.sh [options] <wav> <transcript> <out.mp4>
# e.g. local/animate.sh --system PHDV_matched speech.wav "bin blue at f two now" out.mp4
set -euo pipefail

system=PHDV_matched   # exp/dnn_<system>: PHDV_matched (trained on predicted DVs), PHDV, DV, D (PH), ...
dvs=auto              # predicted | none | auto (predicted where the system has DV inputs)
speaker=              # speaker id prefixing the utterance id (default: the training set's)
utt=                  # utterance id (default: <speaker>-animate-<hash of the audio and text>)
work=exp/animate      # where the data dir and intermediate files go

cmdline="$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <wav> <transcript> <out.mp4>"
  echo "e.g.: $0 speech.wav \"bin blue at f two now\" out.mp4"
  echo "Options: --system <name> (default $system) --dvs predicted|none|auto --speaker <id> --utt <id> --work <dir>"
  exit 1
fi
wav=$1
transcript=$2
out=$3
exp=exp/dnn_$system
for f in "$wav" "$exp/best.pt" "$exp/input.json" exp/aam/model/background.json exp/dv/dv_model.npz; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
[ -n "$speaker" ] || speaker=$(cut -d' ' -f1 data/train/spk2utt | head -n 1)
if [ -z "$utt" ]; then
  utt=$speaker-animate-$( (cat "$wav"; echo "$transcript") | md5sum | cut -c1-8)
fi
words=$(echo "$transcript" | tr -s '[:space:]' ' ' | sed 's/^ //; s/ $//')
if [ -z "$words" ]; then
  echo "$0: ERROR: utterance $utt: empty transcript" >&2
  exit 1
fi
features=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["features"])' "$exp/input.json")
has_dvs=$(python3 -m vsynth.bin.uses_dvs "conf/features/$features.yaml")
[ "$dvs" = auto ] && { [ "$has_dvs" = true ] && dvs=predicted || dvs=none; }
if [ "$dvs" = predicted ] && [ "$has_dvs" = false ]; then
  echo "$0: ERROR: $exp (system $features) was trained without DV inputs; predicted DVs would not change it." >&2
  echo "$0: use --dvs none, or a system with DV features (--system PHDV_matched)" >&2
  exit 1
fi
if [ "$dvs" = none ] && [ "$has_dvs" = true ]; then
  echo "$0: ERROR: $exp (system $features) needs DVs; with no video they can only be predicted (--dvs predicted)" >&2
  exit 1
fi

w=$work/$utt
d=$w/data
mkdir -p "$d" "$w/log"
echo "$cmdline" > "$w/cmdline"
put() {  # write stdin to a data dir file, keeping its time when unchanged so that a rerun does nothing
  cat > "$1.new"
  if cmp -s "$1.new" "$1"; then rm "$1.new"; else mv "$1.new" "$1"; fi
}
echo "$utt $(cd "$(dirname "$wav")" && pwd)/$(basename "$wav")" | put "$d/wav.scp"
echo "$utt $words" | put "$d/text"
echo "$utt $speaker" | put "$d/utt2spk"
echo "$speaker $utt" | put "$d/spk2utt"

log=$w/log/animate.log
: > "$log"
step() {  # run one stage script into the log; on failure show its errors, naming the utterance
  if ! "$@" >> "$log" 2>&1; then
    grep -h "ERROR\|WARNING\|expected\|did not come through" "$log" >&2 || tail -n 20 "$log" >&2
    echo "$0: ERROR: utterance $utt failed in $1; see $log" >&2
    exit 1
  fi
}
step steps/align_phones.sh --nj 1 "$d" "$w/align"
labels=$w/labels_ph
step steps/make_labels.sh --dv-ctm none "$d" "$w/align" "$labels"
extra=()
if [ "$dvs" = predicted ]; then
  step steps/predict_dvs.sh "$labels" exp/dvpred "$w/dvpred"
  labels=$w/labels
  step steps/make_labels.sh --dv-ctm "$w/dvpred/dv.ctm" "$d" "$w/align" "$labels"
  extra=(--require-dvs true)
fi
step steps/dump_features.sh --outputs false "$d" "$labels" exp/dv "$w/dump/$utt"
step steps/synth_dnn.sh "${extra[@]}" --name "animate/$utt" "$exp" "$w/dump" "$utt" exp/dv
step steps/render.sh --nj 1 "$d" "$exp/synth/animate/$utt/feats.scp" exp/aam/model "$w/video"
mkdir -p "$(dirname "$out")"
cp "$w/video/$utt.mp4" "$out.tmp"
mv "$out.tmp" "$out"
echo "$0: $out: utterance $utt ($words), system $system, DVs $dvs, phone timings aligned to $wav"

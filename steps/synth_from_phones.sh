#!/usr/bin/env bash
# Synthesis from phone timings alone, the path every no-video synthesis takes (text-only, audio with
# a transcript, audio recognised): phone-only labels (stage 6), DVs predicted from the phones
# (stage 5), labels with those DVs (stage 6), network inputs from the labels (stage 7, no outputs)
# and each DNN's forward pass + MLPG (stage 9). <data-dir> holds text and phones.ctm, <align-dir> the
# word CTM (words.ctm) that goes with them. Writes <work>/{labels_ph,dvpred,labels,dump/<name>} (with
# --dvs none the inputs go to <work>/dump_ph/<name>, so that a phone-only and a DV system of the same
# recognised or typed phones keep their inputs side by side and a rerun of either does nothing) and
# each system's trajectories in <dnn-exp>/synth/<name>/feats.scp, or (new data scored with trained
# models, leaving their dirs as they were) <synth-root>/<system>/feats.scp with --synth-root
# (<system>: the exp dir's name less "dnn_"), or --synth-dir with one system.
# Each step prints a progress line "synth_from_phones: [k/n] <what>"; a rerun does nothing.
set -euo pipefail

dvs=predicted        # predicted (DVs from the phones, for the systems with DV inputs) | none
dvpred=exp/dvpred    # the DV predictor (stage 5)
dv_dir=exp/dv        # the DV model (stage 4): input layout and DV classes
name="test"          # the set's name under <work>/dump and <dnn-exp>/synth
synth_dir=           # with one system: its trajectories go here instead of <dnn-exp>/synth/<name>
synth_root=          # each system's trajectories under <synth-root>/<system> instead of <dnn-exp>/synth/<name>
features_dir=conf/features
gv=false             # MLPG with global variance (steps/synth_dnn.sh --gv)
gv_weight=1

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -lt 4 ]; then
  echo "Usage: $0 [options] <data-dir> <align-dir> <work-dir> <dnn-exp-dir>..."
  echo "e.g.: $0 --name test_asr data/test_asr exp/asr/test exp/asr/test/synth exp/dnn_PHDV_matched"
  echo "Options: --dvs predicted|none --dvpred <dir> --dv-dir <dir> --name <set> --synth-dir <dir> --synth-root <dir>"
  echo "         --features-dir <dir>"
  echo "         --gv true|false --gv-weight <w>"
  exit 1
fi
data=$1
align=$2
w=$3
shift 3
exps=("$@")
if [ -n "$synth_dir" ] && [ ${#exps[@]} -ne 1 ]; then
  echo "$0: --synth-dir goes with one system, got ${#exps[@]}" >&2
  exit 1
fi
if [ -n "$synth_dir" ] && [ -n "$synth_root" ]; then
  echo "$0: --synth-dir and --synth-root: give one" >&2
  exit 1
fi
[ "$dvs" = predicted ] || [ "$dvs" = none ] || { echo "$0: --dvs is predicted or none, got '$dvs'" >&2; exit 1; }
for e in "${exps[@]}"; do
  [ -f "$e/input.json" ] || { echo "$0: expected file $e/input.json to exist" >&2; exit 1; }
done
num=$((2 + ${#exps[@]}))
[ "$dvs" = predicted ] && num=$((num + 2))
k=0
progress() { k=$((k + 1)); echo "synth_from_phones: [$k/$num] $*"; }

progress "phone labels"
steps/make_labels.sh --dv-ctm none "$data" "$align" "$w/labels_ph"
labels=$w/labels_ph
if [ "$dvs" = predicted ]; then
  progress "DVs predicted from the phones"
  steps/predict_dvs.sh "$w/labels_ph" "$dvpred" "$w/dvpred"
  progress "labels with DVs"
  steps/make_labels.sh --dv-ctm "$w/dvpred/dv.ctm" "$data" "$align" "$w/labels"
  labels=$w/labels
fi
dump=$w/dump
[ "$dvs" = none ] && dump=$w/dump_ph
progress "network inputs"
steps/dump_features.sh --outputs false "$data" "$labels" "$dv_dir" "$dump/$name"
for e in "${exps[@]}"; do
  features=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["features"])' "$e/input.json")
  require=false   # a system with DV inputs reads the predicted DVs, and must find them
  [ "$dvs" = predicted ] && require=$(python3 -m vsynth.bin.uses_dvs "$features_dir/$features.yaml")
  progress "AAM trajectories (DNN + MLPG): $(basename "$e")"
  out=()
  [ -n "$synth_dir" ] && out=(--out-dir "$synth_dir")
  system=$(basename "$e")
  [ -n "$synth_root" ] && out=(--out-dir "$synth_root/${system#dnn_}")
  steps/synth_dnn.sh --gv "$gv" --gv-weight "$gv_weight" --require-dvs "$require" --features-dir "$features_dir" "${out[@]}" --name "$name" \
    "$e" "$dump" "$name" "$dv_dir"
done

#!/usr/bin/env bash
# Animation curves of any AAM trajectory (src/vsynth/animation.py): per frame at --fps, the 34
# landmarks, lip opening, mouth width, a protrusion proxy and jaw opening, and a Rhubarb viseme track
# (A-H, X), as <out>/<utt>.{csv,json,rhubarb.tsv}. The mouth-shape prototypes come from the tracked
# frames of <train-data-dir> at its phones' centres (<out>/mouth_shapes.json), or are those of
# --shapes <json> (another export's, so that exports of several systems learn them once; the
# training set is then not read). With --reference-scp,
# the reference is exported alike (<out>/reference/) and --plot-utt's lip opening is plotted against it.
set -euo pipefail

fps=30
min_cue=0.06
name=synthesis
reference_scp=
plot_utt=
shapes=

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <feats-scp> <train-data-dir> <aam-model-dir> <out-dir>"
  echo "e.g.: $0 --fps 30 exp/dominance/synth/test/feats.scp data/train exp/aam/model exp/curves/Dominance"
  echo "Options: --fps <n> --min-cue <s> --name <system> --reference-scp <scp> --plot-utt <utt> --shapes <json>"
  exit 1
fi
feats=$1
train=$2
aam=$3
out=$4
inputs=("$feats" "$aam/aam.npz" "$aam/background.json")
if [ -n "$shapes" ]; then
  inputs+=("$shapes")
  build=()
  outputs=()
else
  inputs+=("$train/feats.scp" "$train/phones.ctm")
  shapes=$out/mouth_shapes.json
  build=(--shapes-from "$train")
  outputs=(--output "$shapes")
fi
[ -n "$reference_scp" ] && inputs+=("$reference_scp")
for f in "${inputs[@]}"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
options="$fps $min_cue $name $reference_scp $plot_utt mouth-model-2"  # 2: with the ARKit map and OpenXR visemes
. utils/lock.sh "$out"
if up_to_date --options "$options" "$out/.done" "${inputs[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  exit 0
fi
rm -f "$out/.done"
mkdir -p "$out/log"
echo "$cmdline" > "$out/cmdline"
python3 -m vsynth.bin.export_curves export --fps "$fps" --min-cue "$min_cue" --name "$name" \
  ${reference_scp:+--reference-scp "$reference_scp"} ${plot_utt:+--plot-utt "$plot_utt"} \
  "${build[@]}" "$feats" "$aam" "$shapes" "$out" 2>&1 | tee "$out/log/export.log"
utils/mark_done.sh --per-utterance --options "$options" "${outputs[@]}" "$out/.done" "${inputs[@]}"

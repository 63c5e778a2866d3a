#!/usr/bin/env bash
# Stage 10 of run.sh: the test set synthesised from its text alone. Trains the letter-to-sound
# model (steps/train_g2p.sh, on CMUdict) and the phone duration model (steps/train_duration.sh, on
# the phone-only labels) as two jobs, then runs the text front end, predicts the phone timings,
# and synthesises with each model of the table's text rows (timing text / text_ends); each
# synthesis is laid on the reference's time axis, warped through the phone boundaries and stretched
# end to end, into the rows' synth dirs, for scoring (stage 12).
set -euo pipefail

nj=2
cmd=utils/run_local.sh
g2p_conf=conf/g2p.yaml
duration_conf=conf/duration.yaml
gv=false
gv_weight=1

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <systems.tsv> <test-data-dir> <work-dir>"
  echo "e.g.: $0 --nj 2 exp/systems.tsv data/test exp/tts/test"
  echo "Options: --nj <n> --cmd <runner> --g2p-conf <yaml> --duration-conf <yaml> --gv true|false --gv-weight <w>"
  exit 1
fi
table=$1
data=$2
w=$3
for f in "$table" "$data/text" "$data/spk2utt" exp/labels_ph/train/.done exp/labels_ph/dev/.done; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done

mkdir -p "$w/log"
. utils/job_list.sh   # job_line, job_list_cmd
{
  job_line steps/train_g2p.sh --nj 1 --g2p-config "$g2p_conf" exp/g2p
  job_line steps/train_duration.sh --duration-config "$duration_conf" exp/labels_ph/train exp/labels_ph/dev \
    exp/duration dev=exp/labels_ph/dev test=exp/labels_ph/test
} > "$w/log/text_models.list"
$cmd --max-jobs-run "$nj" JOB=1:2 "$w/log/text_models.JOB.log" "$(job_list_cmd "$w/log/text_models.list")"
grep "^|" exp/g2p/report.md | tail -n 2
grep "^| test" exp/duration/report.md

text_data=$(dirname "$data")/$(basename "$data")_text
steps/text_frontend.sh --ids true --g2p exp/g2p/g2p.npz "$data/text" "$(cut -d' ' -f1 "$data/spk2utt" | head -n 1)" \
  "$text_data"
steps/time_text.sh "$text_data" exp/duration "$w/align"
mapfile -t models < <(python3 -m vsynth.bin.systems select --timing text --columns model_dir "$table")
[ "${#models[@]}" -gt 0 ] || { echo "$0: $table has no text-only rows; nothing to synthesise"; exit 0; }
steps/synth_from_phones.sh --gv "$gv" --gv-weight "$gv_weight" --dvs predicted --name "$(basename "$text_data")" \
  "$text_data" "$w/align" "$w" "${models[@]}"
for timing in text text_ends; do
  anchors=phones
  [ "$timing" = text_ends ] && anchors=ends
  listed=$(python3 -m vsynth.bin.systems select --timing "$timing" --columns model_dir,synth_dir "$table")
  mapfile -t rows <<< "$listed"
  for row in "${rows[@]}"; do
    IFS=$'\t' read -r model out <<< "$row"
    steps/warp_to_reference.sh --anchors "$anchors" "$data" "$w/align/phones.ctm" \
      "$model/synth/$(basename "$text_data")/feats.scp" "$out"
  done
done

#!/usr/bin/env bash
# Stage 14 of run.sh: package the viewing tests (docs/abtest.md) of systems of the table of
# syntheses, named in advance (not picked on test scores), with steps/package_abtest.sh:
#   ab               <exp>/abtest: --systems side by side (the seed's subjective test)
#   mos              <exp>/mos: --mos-systems and the hidden real recording, rated 1-5
#   intelligibility  <exp>/intelligibility: --intel-systems, the real face and audio alone, in noise
# The tests share the renders (<exp>/abtest/video). Once votes are in (<dir>/votes.sqlite,
# vsynth.bin.abtest_serve) each is analysed into <dir>/results/RESULTS.md.
set -euo pipefail

nj=2
tests="ab mos intelligibility"
systems="PHDV_matched HSMM"        # the seed's A/B test: DNN PH+DV against the HMM
mos_systems="PHDV_matched HSMM"
intel_systems="PHDV_matched HSMM"
intel_sentences=24

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <systems.tsv> <test-data-dir> <aam-model-dir> <exp-dir>"
  echo "e.g.: $0 --systems \"PHDV_matched HSMM\" exp/systems.tsv data/test exp/aam/model exp"
  echo "Options: --nj <n> --tests <ab mos intelligibility> --systems <names> --mos-systems <names>"
  echo "         --intel-systems <names> --intel-sentences <n>"
  exit 1
fi
table=$1
data=$2
model=$3
exp=$4
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }

for t in $tests; do
  case $t in
    ab) names=$systems; dir=$exp/abtest; need=2; opts=(--name "Lip animation A/B test") ;;
    mos) names=$mos_systems; dir=$exp/mos; need=1; opts=(--name "Lip animation rating test") ;;
    intelligibility) names=$intel_systems; dir=$exp/intelligibility; need=1
      opts=(--name "Lip reading in noise" --max-sentences "$intel_sentences") ;;
    *) echo "$0: unknown test $t (ab, mos, intelligibility)" >&2; exit 1 ;;
  esac
  chosen=$(python3 -m vsynth.bin.systems select --names "$names" --skip-unknown --done true --scp "$table")
  mapfile -t chosen <<< "$chosen"
  if [ -z "${chosen[0]}" ] || [ "${#chosen[@]}" -lt "$need" ]; then
    echo "$0: no $t test to package: fewer than $need of the systems \"$names\" have test syntheses (stage 9)"
    continue
  fi
  if [ "$t" != ab ] && [ ! -f "$data/video.scp" ]; then
    echo "$0: no $t test to package: it needs the real recordings ($data/video.scp)"
    continue
  fi
  if [ "$t" = intelligibility ] && [ ! -f "$data/wav.scp" ]; then
    echo "$0: no intelligibility test to package: it needs the recordings' audio ($data/wav.scp)"
    continue
  fi
  if [ "$t" = intelligibility ] && ! python3 -m vsynth.bin.abtest_keywords "$data/text"; then
    echo "$0: no intelligibility test to package: its sentences are not GRID's (a letter and a digit)"
    continue
  fi
  echo "$0: packaging the $t test of ${chosen[*]%%=*} -> $dir/test.json"
  steps/package_abtest.sh --nj "$nj" --mode "$t" --render-dir "$exp/abtest/video" "${opts[@]}" \
    "$data" "$model" "$dir" "${chosen[@]}"
  if [ -f "$dir/votes.sqlite" ]; then
    python3 -m vsynth.bin.abtest_analyse --csv "$dir/votes.csv" "$dir/test.json" "$dir/votes.sqlite" "$dir/results"
  else
    echo "$0: serve it to viewers with: python -m vsynth.bin.abtest_serve --db $dir/votes.sqlite $dir/test.json"
  fi
done

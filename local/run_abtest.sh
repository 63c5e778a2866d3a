#!/usr/bin/env bash
# Stage 14 of run.sh: package the viewers' A/B test (the seed's subjective test) of --systems, no-video
# systems of the table of syntheses fixed in advance (not picked on test scores), with
# steps/package_abtest.sh; once votes are in (<dir>/votes.sqlite, vsynth.bin.abtest_serve) analyse
# them into <dir>/results/RESULTS.md.
set -euo pipefail

nj=2
systems="PHDV_matched HSMM"   # the seed's: DNN PH+DV against the HMM

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 4 ]; then
  echo "Usage: $0 [options] <systems.tsv> <test-data-dir> <aam-model-dir> <dir>"
  echo "e.g.: $0 --systems \"PHDV_matched HSMM\" exp/systems.tsv data/test exp/aam/model exp/abtest"
  echo "Options: --nj <n> --systems <names>"
  exit 1
fi
table=$1
data=$2
model=$3
dir=$4
[ -f "$table" ] || { echo "$0: expected file $table to exist" >&2; exit 1; }

chosen=$(python3 -m vsynth.bin.systems select --names "$systems" --skip-unknown --done true --scp "$table")
mapfile -t chosen <<< "$chosen"
if [ -z "${chosen[0]}" ] || [ "${#chosen[@]}" -lt 2 ]; then
  echo "$0: no A/B test to package: fewer than two of the systems \"$systems\" have test syntheses (stage 9)"
  exit 0
fi
echo "$0: packaging the A/B test of ${chosen[*]%%=*} (the seed's viewer test) -> $dir/test.json"
steps/package_abtest.sh --nj "$nj" "$data" "$model" "$dir" "${chosen[@]}"
if [ -f "$dir/votes.sqlite" ]; then
  python3 -m vsynth.bin.abtest_analyse --csv "$dir/votes.csv" "$dir/test.json" "$dir/votes.sqlite" "$dir/results"
else
  echo "$0: serve it to viewers with: python -m vsynth.bin.abtest_serve --db $dir/votes.sqlite $dir/test.json"
fi

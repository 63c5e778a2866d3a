#!/usr/bin/env bash
# Benchmark (not a test): stage-1 alignment throughput in utterances/s at nj=1 and nj=2, on the
# first <num-utts> utterances of data/train (run stage 0 first). Also checks both give the same bytes.
#   tests/bench/align_throughput.sh [num-utts]
set -euo pipefail
cd "$(dirname "$0")/../.."
. ./path.sh
num_utts=${1:-200}
[ -f data/train/wav.scp ] || { echo "$0: run ./run.sh --stage 0 --stop-stage 0 first" >&2; exit 1; }
work=$(mktemp -d exp/bench_align.XXXXXX)
trap 'rm -rf "$work"' EXIT
head -n "$num_utts" data/train/utt2spk | cut -d' ' -f1 > "$work/utts"
for nj in 1 2; do
  utils/subset_data_dir.sh --utt-list "$work/utts" data/train "$work/data$nj" > /dev/null
  rm -f "$work/data$nj/phones.ctm"
  start=$EPOCHREALTIME
  steps/align_phones.sh --nj "$nj" "$work/data$nj" "$work/exp$nj" > "$work/log$nj" 2>&1
  end=$EPOCHREALTIME
  n=$(cut -d' ' -f1 "$work/data$nj/phones.ctm" | uniq | wc -l)
  python3 -c "import sys; n, t = int(sys.argv[1]), float(sys.argv[2]); print(f'nj={sys.argv[3]}: {n} utterances in {t:.1f} s = {n / t:.1f} utt/s')" \
    "$n" "$(python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$end")" "$nj"
done
if cmp -s "$work/data1/phones.ctm" "$work/data2/phones.ctm"; then
  echo "phones.ctm of nj=1 and nj=2: byte-identical"
else
  echo "phones.ctm of nj=1 and nj=2: DIFFER" >&2; exit 1
fi

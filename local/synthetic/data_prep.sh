#!/usr/bin/env bash
# Stage 0 for the embedded synthetic corpus: generate it (once, under <cache-dir>/<config-hash>/),
# then write data/{train,dev,test} with video.scp, text, utt2spk, spk2utt, phones.ctm and words.ctm.
# The corpus ships exact phone timings, so stage 1 (alignment) skips it; it has no audio.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
num_utts=          # default: the generator config's
seed=              # default: the generator config's
generator_config=conf/synthetic.yaml

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <cache-dir> <data-dir>"
  echo "e.g.: $0 --nj 4 --num-utts 300 --seed 1 downloads/synthetic data"
  echo "Options: --nj <n> --cmd <cmd> --num-utts <n> --seed <n> --generator-config <yaml>"
  exit 1
fi
cache=$1
data=$2
[ -f "$generator_config" ] || { echo "$0: expected file $generator_config to exist" >&2; exit 1; }

# The corpus dir is named by the settings, so corpora of different settings live side by side.
key=$( { python3 -m vsynth.bin.show_config "$generator_config"; echo "num_utts=$num_utts seed=$seed"; } \
  | sha256sum | cut -c1-12)
corpus=$cache/$key
if [ ! -f "$corpus/.done" ]; then
  mkdir -p "$corpus/log"
  overrides=()
  [ -n "$num_utts" ] && overrides+=(--num-utts "$num_utts")
  [ -n "$seed" ] && overrides+=(--seed "$seed")
  python3 -m vsynth.bin.synthetic_corpus plan --config "$generator_config" "${overrides[@]}" "$corpus"
  n=$(wc -l < "$corpus/text")
  [ "$nj" -gt "$n" ] && nj=$n
  cut -d' ' -f1 "$corpus/text" > "$corpus/utts"
  split -n "l/$nj" -d -a 3 "$corpus/utts" "$corpus/log/utts."
  for j in $(seq "$nj"); do mv "$corpus/log/utts.$(printf %03d $((j - 1)))" "$corpus/log/utts.$j"; done
  echo "$0: rendering $n synthetic utterances with $nj jobs into $corpus"
  $cmd JOB=1:"$nj" "$corpus/log/render.JOB.log" \
    python3 -m vsynth.bin.synthetic_corpus render --utt-list "$corpus/log/utts.JOB" "$corpus"
  python3 -m vsynth.bin.synthetic_corpus preview "$corpus" "$corpus/preview.png"
  touch "$corpus/.done"
else
  echo "$0: synthetic corpus $corpus is already generated"
fi

if [ -f "$data/local/synthetic/.done" ] && [ "$(cat "$data/local/synthetic/corpus_root")" = "$corpus" ]; then
  echo "$0: $data/{train,dev,test} are up to date with $corpus; nothing to do"
  exit 0
fi
python3 -m vsynth.bin.synthetic_data_dirs "$corpus" "$data"
for x in train dev test; do
  utils/validate_data_dir.sh "$data/$x"
done
mkdir -p "$data/local/synthetic"
echo "$corpus" > "$data/local/synthetic/corpus_root"
touch "$data/local/synthetic/.done"
echo "$0: train/dev/test = $(wc -l < "$data/train/utt2spk")/$(wc -l < "$data/dev/utt2spk")/$(wc -l < "$data/test/utt2spk") utterances"

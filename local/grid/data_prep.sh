#!/usr/bin/env bash
# Stage 0 for GRID: data/{train,dev,test} of one speaker from <grid-root>/<speaker>/{video,align}
# (or, for s1, the flat layout <grid-root>/{video,align}): video/<id>.mp4 and align/<id>.align.
# The test set is the speaker's shipped list (local/grid/test_ids/<speaker>.txt; s1's is the fixed 50)
# or, for a speaker without one, a seeded choice of 50 recorded in <data>/local/grid/test_ids.txt;
# a test set that comes out smaller than its list is an error.
# Each data dir gets video.scp, wav.scp (16 kHz mono wav files extracted once with PyAV), text
# (the .align words without sil/sp), utt2spk, spk2utt and words.ctm (the corpus word alignments).
# Bad utterances (missing or corrupt files, no audio, words that disagree with the id) are named
# and skipped; the stage fails if fewer than 95% come through.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
speaker=s1
test_list=        # default: local/grid/test_ids/<speaker>.txt where shipped, else a seeded choice
num_test=50       # the size of that seeded choice
dev_fraction=0.1                     # share of the rest that goes to dev
seed=0                               # seed of the dev selection
min_fraction=0.95                    # fewest share of utterances that must come through

cmdline="$0 $*"  # recorded in the output dir, with the number of jobs
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <grid-root> <data-dir>"
  echo "e.g.: $0 --nj 4 downloads/grid data"
  echo "Options: --nj <n> --cmd <cmd> --speaker <id> --test-list <file> --num-test <n> --dev-fraction <f> --seed <n>"
  exit 1
fi
grid=$1
data=$2
local_dir=$data/local/grid

root=$(local/grid/speaker_root.sh "$grid" "$speaker") || exit 1
[ -z "$test_list" ] && [ -f "local/grid/test_ids/$speaker.txt" ] && test_list=local/grid/test_ids/$speaker.txt
inputs=("$root/video" "$root/align")
if [ -n "$test_list" ]; then
  [ -f "$test_list" ] || { echo "$0: expected file $test_list to exist" >&2; exit 1; }
  inputs+=("$test_list")
  split="test: the $(wc -l < "$test_list") utterances of $test_list; dev: $dev_fraction of the rest, seed $seed"
else
  split="test: a seeded choice of $num_test (seed $seed, recorded in $local_dir/test_ids.txt); dev: $dev_fraction of the rest, seed $seed"
fi
options="speaker=$speaker num_test=$num_test dev_fraction=$dev_fraction seed=$seed"

. utils/lock.sh "$local_dir"
if up_to_date --options "$options" "$local_dir/.done" "${inputs[@]}"; then
  echo "$0: $data/{train,dev,test} are up to date with $root; nothing to do"
  exit 0
fi

mkdir -p "$local_dir/log"
echo "$cmdline" > "$local_dir/cmdline"
python3 -m vsynth.bin.grid_prepare --speaker "$speaker" --test-list "$test_list" --num-test "$num_test" \
  --dev-fraction "$dev_fraction" --seed "$seed" "$root" "$local_dir" 2> >(tee "$local_dir/log/prepare.log" >&2)

all=$local_dir/all
num_utts=$(wc -l < "$all/utt2spk")
[ "$num_utts" -gt 0 ] || { echo "$0: no usable utterance in $root" >&2; exit 1; }
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
utils/split_data.sh "$all" "$nj"
echo "$nj" > "$local_dir/num_jobs"

echo "$0: checking $num_utts videos and extracting their audio with $nj jobs"
$cmd JOB=1:"$nj" "$local_dir/log/extract_audio.JOB.log" \
  python3 -m vsynth.bin.extract_audio --wav-dir "$local_dir/wav" \
    "$all/split$nj/JOB/video.scp" "$local_dir/wav.JOB.scp" "$local_dir/bad_utts.extract.JOB"

wavs=() bads=()
for n in $(seq "$nj"); do wavs+=("$local_dir/wav.$n.scp"); bads+=("$local_dir/bad_utts.extract.$n"); done
utils/atomic_write.sh "$all/wav.scp" cat "${wavs[@]}"
utils/atomic_write.sh "$local_dir/bad_utts.extract" cat "${bads[@]}"
utils/fix_data_dir.sh "$all"

python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$local_dir/candidates.list" "$all/utt2spk" "$local_dir/bad_utts.prep" "$local_dir/bad_utts.extract"

# A test-only set (every utterance on the test list: new clips to score or synthesise with models
# trained elsewhere) has no train or dev dir; the stages that train refuse it, saying so.
sets=()
for x in train dev test; do
  if [ "$x" != test ] && [ ! -s "$local_dir/$x.list" ]; then
    echo "$0: no $x utterances: a test-only set (data/$x is not written; score it with trained models)"
    rm -rf "${data:?}/$x"
    continue
  fi
  sets+=("$x")
  rm -rf "$data/$x.tmp"
  utils/subset_data_dir.sh --utt-list "$local_dir/$x.list" "$all" "$data/$x.tmp"
  utils/validate_data_dir.sh "$data/$x.tmp"
done
# Every test utterance of the list must be there: a smaller test set would score something else.
python3 -m vsynth.bin.check_survivors --what "$0 (test set)" --min-fraction 1 \
  "$local_dir/test.list" "$data/test.tmp/utt2spk" "$local_dir/bad_utts.prep" "$local_dir/bad_utts.extract"
for x in "${sets[@]}"; do
  rm -rf "${data:?}/$x"
  mv "$data/$x.tmp" "$data/$x"
done
echo "$root" | utils/atomic_write.sh "$local_dir/corpus_root"
echo "$split" | utils/atomic_write.sh "$local_dir/split"
outs=()
for x in "${sets[@]}"; do outs+=(--output "$data/$x/utt2spk"); done
utils/mark_done.sh --options "$options" "${outs[@]}" "$local_dir/.done" "${inputs[@]}"
echo "$0: speaker $speaker: $split"
echo "$0: train/dev/test = $(for x in train dev test; do [ -f "$data/$x/utt2spk" ] && wc -l < "$data/$x/utt2spk" || echo 0; done | paste -sd/) utterances"

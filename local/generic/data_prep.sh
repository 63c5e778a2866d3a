#!/usr/bin/env bash
# Stage 0 for a corpus in the generic layout (src/vsynth/corpus/generic.py; docs/porting.md, "Porting to
# a new speaker"): a folder of <id>.mp4 videos (any frame rate and size) with <id>.txt transcripts
# and, optionally, <id>.TextGrid or words.ctm/phones.ctm alignments.
# Each data dir gets video.scp, wav.scp (16 kHz mono, extracted once), text, utt2spk, spk2utt and
# the shipped alignments (words.ctm; phones.ctm with a phone_timings marker, which makes stage 1
# use them instead of aligning the audio). A corpus without audio must ship phone timings.
# The split is a seeded test/dev fraction, or given lists. Bad utterances are named and skipped;
# the stage fails under 95%, and when the test set comes out smaller than asked for.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
speaker=                 # speaker id (default: the corpus folder's name)
test_list=               # file of test ids (<id> or <speaker>-<id>); default: --test-fraction of them
dev_list=                # file of dev ids; default: --dev-fraction of the utterances
test_fraction=0.1        # share of the utterances for test when there is no list
dev_fraction=0.1         # share for dev when there is no list
seed=0                   # seed of the split
min_fraction=0.95        # fewest share of utterances that must come through

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <corpus-dir> <data-dir>"
  echo "e.g.: $0 --speaker anna --test-fraction 0.1 /data/anna data"
  echo "Options: --nj <n> --cmd <cmd> --speaker <id> --test-list <file> --dev-list <file>"
  echo "         --test-fraction <f> --dev-fraction <f> --seed <n>"
  exit 1
fi
root=$1
data=$2
local_dir=$data/local/generic

[ -d "$root" ] || { echo "$0: the corpus directory $root does not exist" >&2; exit 1; }
[ -n "$speaker" ] || speaker=$(basename "$(cd "$root" && pwd)")
for f in "$test_list" "$dev_list"; do
  [ -z "$f" ] || [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$root")
[ -n "$test_list" ] && inputs+=("$test_list")
[ -n "$dev_list" ] && inputs+=("$dev_list")
options="speaker=$speaker test_fraction=$test_fraction dev_fraction=$dev_fraction seed=$seed"
options="$options test_list=$test_list dev_list=$dev_list"

. utils/lock.sh "$local_dir"
if up_to_date --options "$options" "$local_dir/.done" "${inputs[@]}"; then
  echo "$0: $data/{train,dev,test} are up to date with $root; nothing to do"
  exit 0
fi
rm -f "$local_dir/.done"
mkdir -p "$local_dir/log"
echo "$cmdline" > "$local_dir/cmdline"
python3 -m vsynth.bin.generic_prepare --speaker "$speaker" --test-list "$test_list" --dev-list "$dev_list" \
  --test-fraction "$test_fraction" --dev-fraction "$dev_fraction" --seed "$seed" "$root" "$local_dir" \
  2> >(tee "$local_dir/log/prepare.log" >&2)

all=$local_dir/all
num_utts=$(wc -l < "$all/utt2spk")
[ "$num_utts" -gt 0 ] || { echo "$0: no usable utterance in $root (see $local_dir/log/prepare.log)" >&2; exit 1; }
audio=$(python3 -c 'import json, sys; print(str(json.load(open(sys.argv[1]))["audio"]).lower())' "$local_dir/summary.json")
extract=()
if [ "$audio" = false ]; then
  if [ ! -f "$all/phones.ctm" ]; then
    echo "$0: the videos of $root have no audio and the corpus ships no phone timings (<id>.TextGrid with a" \
      "phones tier, or phones.ctm): stage 1 needs the audio to align the transcripts" >&2
    exit 1
  fi
  extract=(--no-audio)
  echo "$0: the videos have no audio: checking them only (phone timings come from the corpus)"
fi
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
utils/split_data.sh "$all" "$nj"

echo "$0: checking $num_utts videos and extracting their audio with $nj jobs"
$cmd JOB=1:"$nj" "$local_dir/log/extract_audio.JOB.log" \
  python3 -m vsynth.bin.extract_audio "${extract[@]}" --wav-dir "$local_dir/wav" \
    "$all/split$nj/JOB/video.scp" "$local_dir/wav.JOB.scp" "$local_dir/bad_utts.extract.JOB"
wavs=() bads=()
for n in $(seq "$nj"); do wavs+=("$local_dir/wav.$n.scp"); bads+=("$local_dir/bad_utts.extract.$n"); done
utils/atomic_write.sh "$local_dir/bad_utts.extract" cat "${bads[@]}"
if [ "$audio" = true ]; then
  utils/atomic_write.sh "$all/wav.scp" cat "${wavs[@]}"
else
  rm -f "$all/wav.scp"
  utils/atomic_write.sh "$all/utt2spk.kept" utils/filter_scp.sh --exclude "$local_dir/bad_utts.extract" "$all/utt2spk"
  mv "$all/utt2spk.kept" "$all/utt2spk"
fi
rm -f "$local_dir"/wav.*.scp "$local_dir"/bad_utts.extract.*
utils/fix_data_dir.sh "$all"

python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$local_dir/candidates.list" "$all/utt2spk" "$local_dir/bad_utts.prep" "$local_dir/bad_utts.extract"

# A test-only set (every clip on the test list: new clips to score or synthesise with models trained
# elsewhere) has no train or dev dir; the stages that train refuse it, saying so.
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
  if [ -f "$all/phones.ctm" ]; then
    echo "corpus $root" > "$data/$x.tmp/phone_timings"   # stage 1 keeps the shipped phone timings
  fi
  utils/validate_data_dir.sh --need-video true "$data/$x.tmp"
done
# Every test utterance asked for must be there: a smaller test set would score something else.
python3 -m vsynth.bin.check_survivors --what "$0 (test set)" --min-fraction 1 \
  "$local_dir/test.list" "$data/test.tmp/utt2spk" "$local_dir/bad_utts.prep" "$local_dir/bad_utts.extract"
for x in "${sets[@]}"; do
  rm -rf "${data:?}/$x"
  mv "$data/$x.tmp" "$data/$x"
done
[ -f "$root/lexicon.txt" ] && for x in "${sets[@]}"; do cp "$root/lexicon.txt" "$data/$x/lexicon.txt"; done
echo "$root" | utils/atomic_write.sh "$local_dir/corpus_root"
outs=()
for x in "${sets[@]}"; do outs+=(--output "$data/$x/utt2spk"); done
utils/mark_done.sh --options "$options" "${outs[@]}" "$local_dir/.done" "${inputs[@]}"
echo "$0: speaker $speaker: train/dev/test = $(for x in train dev test; do [ -f "$data/$x/utt2spk" ] && wc -l < "$data/$x/utt2spk" || echo 0; done | paste -sd/) utterances"

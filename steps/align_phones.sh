#!/usr/bin/env bash
# Stage 1: phone forced alignment with pocketsphinx (en-us model), constrained to the transcript.
# Writes <data>/phones.ctm (41-symbol set, 10 ms) and <exp>/words.ctm, and, where the data dir has the
# corpus word alignments (words.ctm), the word-boundary agreement in <exp>/word_boundaries.json.
# Utterances that fail are named and dropped from the data dir; the stage fails under 95%.
# A data dir whose corpus ships phone timings (phones.ctm, with the phone_timings marker stage 0
# writes, or without audio at all) is left as it is.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
min_fraction=0.95
retry_wide_beams=false   # true: search again with wide beams where the default ones find nothing (eSpeak NG's
                         # speech, whose transcript is right; a wrong transcript would be forced onto a recording)

cmdline="$0 $*"  # recorded in the output dir, with the number of jobs
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <data-dir> <exp-dir>"
  echo "e.g.: $0 --nj 4 data/train exp/align/train"
  echo "Options: --nj <n> --cmd <cmd> --min-fraction <f>"
  exit 1
fi
data=$1
dir=$2

if [ ! -f "$data/wav.scp" ] && [ -f "$data/phones.ctm" ]; then
  echo "$0: $data has no audio and its corpus ships phone timings (phones.ctm); skipping alignment"
  exit 0
fi
if [ -f "$data/phone_timings" ] && [ -f "$data/phones.ctm" ]; then
  echo "$0: the corpus of $data ships phone timings (phones.ctm; $(cat "$data/phone_timings")); skipping alignment"
  exit 0
fi
for f in "$data/wav.scp" "$data/text" "$data/utt2spk"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir" "$data"
inputs=("$data/wav.scp" "$data/text")
[ -f "$data/lexicon.txt" ] && inputs+=("$data/lexicon.txt")
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $data/phones.ctm is up to date; nothing to do"
  exit 0
fi
# Missing wav files are left to the jobs, which skip and name each; the 95% rule then decides.
utils/validate_data_dir.sh --check-files false --need-video false "$data"  # alignment needs no video

rm -f "$dir/.done"
mkdir -p "$dir/log"
num_utts=$(wc -l < "$data/utt2spk")
[ "$nj" -gt "$num_utts" ] && nj=$num_utts
echo "$nj" > "$dir/num_jobs"
echo "$cmdline" > "$dir/cmdline"
utils/split_data.sh "$data" "$nj"
sdata=$data/split$nj

extra=()  # the front end's pronunciations (words neither dictionary has), where the data dir has them
[ -f "$data/lexicon.txt" ] && extra+=(--lexicon "$data/lexicon.txt")
$cmd JOB=1:"$nj" "$dir/log/align.JOB.log" \
  python3 -m vsynth.bin.align_phones --retry-wide-beams "$retry_wide_beams" "${extra[@]}" "$sdata/JOB/wav.scp" "$sdata/JOB/text" \
    "$dir/phones.JOB.ctm" "$dir/words.JOB.ctm" "$dir/bad_utts.JOB"

# Jobs hold contiguous runs of the sorted utterances, so concatenating in job order stays sorted.
for name in phones words bad_utts; do
  parts=()
  for n in $(seq "$nj"); do
    if [ "$name" = bad_utts ]; then parts+=("$dir/bad_utts.$n"); else parts+=("$dir/$name.$n.ctm"); fi
  done
  if [ "$name" = bad_utts ]; then dest=$dir/bad_utts; else dest=$dir/$name.ctm; fi
  utils/atomic_write.sh "$dest" cat "${parts[@]}"
done
rm -f "$dir"/phones.*.ctm "$dir"/words.*.ctm "$dir"/bad_utts.*
cut -d' ' -f1 "$dir/phones.ctm" | uniq | utils/atomic_write.sh "$dir/aligned_utts"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/aligned_utts" "$dir/bad_utts"

if [ -f "$data/words.ctm" ]; then
  python3 -m vsynth.bin.compare_word_boundaries "$data/words.ctm" "$dir/words.ctm" "$dir/word_boundaries.json" \
    | tee "$dir/log/word_boundaries.log"
fi
utils/atomic_write.sh "$data/phones.ctm" < "$dir/phones.ctm"
utils/fix_data_dir.sh --recorded-by "stage ${VSYNTH_STAGE:-?} ($0)" "$data"
utils/validate_data_dir.sh --need-video false "$data"
utils/mark_done.sh --per-utterance --output "$data/phones.ctm" --output "$dir/words.ctm" "$dir/.done" "${inputs[@]}"

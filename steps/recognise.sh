#!/usr/bin/env bash
# Phones from audio alone: recognise each recording of <data-in>/wav.scp with pocketsphinx (no
# transcript is read) and write a data dir <data-out> that holds the recognised text and phone
# timings (text, phones.ctm, words.ctm, wav.scp, utt2spk, spk2utt), with the word CTM, per-recording details
# (recognition.tsv: which path, whether the phone-loop fallback took over and why) and the logs in
# <exp-dir>. The labels (stage 6) read <data-out> and <exp-dir>/words.ctm as they read stage 1's.
# With --reference <data-dir> (its text and forced-aligned phones.ctm), also scores the recognition:
# <exp-dir>/score.json (WER, PER, phone boundary agreement). Recordings that fail (no speech, not
# audio, truncated, too long) are named and left out; the stage fails under 95%.
set -euo pipefail

mode=lm               # lm (general English LM) | grammar (--grammar <jsgf> or --words <list>) | allphone
grammar=              # JSGF grammar of the grammar mode, e.g. local/grid/grid.jsgf
words=                # word list of the grammar mode (a word loop)
fallback=true         # phone loop for pieces whose words are unreliable
min_confidence=0.0    # lm mode: fall back where the mean word posterior is below this
lw=                   # language weight (default: pocketsphinx's)
max_piece=20          # longest piece decoded at once (s); longer recordings are cut at pauses
max_duration=3600     # longest recording accepted (s)
reference=            # data dir with the transcript and its forced alignment, for scoring
nj=4
cmd=utils/run_local.sh
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <data-in> <exp-dir> <data-out>"
  echo "e.g.: $0 --mode grammar --grammar local/grid/grid.jsgf --reference data/test data/test exp/asr/test/grammar data/test_asr_grammar"
  echo "Options: --mode lm|grammar|allphone --grammar <jsgf> --words <file> --fallback true|false --min-confidence <p>"
  echo "         --lw <w> --max-piece <s> --max-duration <s> --reference <data-dir> --nj <n> --cmd <cmd> --min-fraction <f>"
  exit 1
fi
src=$1
dir=$2
data=$3
[ -f "$src/wav.scp" ] || { echo "$0: expected file $src/wav.scp to exist" >&2; exit 1; }
inputs=("$src/wav.scp")
opts=(--mode "$mode" --fallback "$fallback" --min-confidence "$min_confidence" --max-piece "$max_piece"
  --max-duration "$max_duration")
[ -n "$lw" ] && opts+=(--lw "$lw")
for f in "$grammar" "$words"; do
  [ -z "$f" ] || [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
[ -n "$grammar" ] && opts+=(--grammar "$grammar") && inputs+=("$grammar")
[ -n "$words" ] && opts+=(--words "$words") && inputs+=("$words")
[ -f "$src/lexicon.txt" ] && opts+=(--lexicon "$src/lexicon.txt") && inputs+=("$src/lexicon.txt")
if [ -n "$reference" ]; then
  for f in "$reference/text" "$reference/phones.ctm"; do
    [ -f "$f" ] || { echo "$0: expected file $f to exist (--reference)" >&2; exit 1; }
  done
  inputs+=("$reference/text" "$reference/phones.ctm")
fi
. utils/lock.sh "$dir" "$data"
if up_to_date --options "${opts[*]} $reference" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log" "$dir/split"
echo "$cmdline" > "$dir/cmdline"
num=$(wc -l < "$src/wav.scp")
[ "$num" -gt 0 ] || { echo "$0: $src/wav.scp is empty" >&2; exit 1; }
[ "$nj" -gt "$num" ] && nj=$num
rm -rf "$dir/split"
mkdir -p "$dir/split"
for n in $(seq "$nj"); do  # contiguous runs of the sorted recordings
  awk -v n="$n" -v nj="$nj" -v num="$num" 'NR > int((n-1)*num/nj) && NR <= int(n*num/nj)' "$src/wav.scp" \
    > "$dir/split/wav.$n.scp"
done
$cmd JOB=1:"$nj" "$dir/log/recognise.JOB.log" \
  python3 -m vsynth.bin.recognise "${opts[@]}" "$dir/split/wav.JOB.scp" "$dir/split/JOB"

for f in text phones.ctm words.ctm bad; do
  parts=()
  for n in $(seq "$nj"); do parts+=("$dir/split/$n/$f"); done
  utils/atomic_write.sh "$dir/$f" cat "${parts[@]}"
done
{ head -n 1 "$dir/split/1/recognition.tsv"; for n in $(seq "$nj"); do tail -n +2 "$dir/split/$n/recognition.tsv"; done; } \
  > "$dir/recognition.tsv"
cat "$dir"/split/*/timing | awk '{w += $1; a += $2} END {printf "%.4f\n", (a > 0 ? w / a : 0)}' > "$dir/rtf"
grep -h "phone-loop fallback (" "$dir"/log/recognise.*.log | sed 's/^recognise: /  /' > "$dir/fallbacks" || true
[ -s "$dir/fallbacks" ] && echo "$0: the phone loop took over for $(wc -l < "$dir/fallbacks") of $num recordings (see $dir/fallbacks)"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" "$src/wav.scp" "$dir/text" "$dir/bad"

mkdir -p "$data"
for f in text phones.ctm words.ctm; do
  utils/atomic_write.sh "$data/$f" < "$dir/$f"
done
utils/atomic_write.sh "$data/wav.scp" utils/filter_scp.sh "$dir/text" "$src/wav.scp"
if [ -f "$src/utt2spk" ]; then
  utils/atomic_write.sh "$data/utt2spk" utils/filter_scp.sh "$dir/text" "$src/utt2spk"
else
  # shellcheck disable=SC2016
  utils/atomic_write.sh "$data/utt2spk" awk '{print $1, $1}' "$dir/text"
fi
utils/atomic_write.sh "$data/spk2utt" utils/utt2spk_to_spk2utt.sh "$data/utt2spk"
rm -f "$data/lexicon.txt"
utils/validate_data_dir.sh --need-video false "$data"
if [ -n "$reference" ]; then
  shown=$mode
  [ -n "$words" ] && shown="$mode (word list)"
  python3 -m vsynth.bin.score_recognition --mode "$shown" --utt-list "$src/wav.scp" "$reference/text" "$reference/phones.ctm" "$dir" \
    "$dir/score.json" | tee "$dir/log/score.log"
fi
utils/mark_done.sh --per-utterance --options "${opts[*]} $reference" --output "$data/text" --output "$data/phones.ctm" \
  "$dir/.done" "${inputs[@]}"

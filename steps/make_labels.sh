#!/usr/bin/env bash
# Stage 6: contextual labels. Builds the linguistic layer (phrases, words, syllables by maximum onset,
# CMUdict stress, or <data>/lexicon.txt's where the text front end wrote one) from <data>/{text,phones.ctm}
# and a word CTM, adds the DV segments of <data>/dv.ctm,
# and writes HTS-style full-context labels: the phone tier <exp>/lab/<utt>.lab (<exp>/labels.scp) and
# the DV tier <exp>/lab/<utt>.dv.lab (<exp>/dv_labels.scp). These labels are the one input of the
# stages after it: an edited label file changes what they see. The question file
# (conf/questions/*.hed) is checked with the project's parser and copied into <exp>.
set -euo pipefail

questions=conf/questions/questions_vsynth.hed
pause_threshold=0.1   # pauses (sp) at least this long (s) split phrases; silences always do
dv_ctm=               # the DV tier: default <data>/dv.ctm where present; "none": phone-only labels
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <data-dir> <align-dir> <exp-dir>"
  echo "e.g.: $0 data/test exp/align/test exp/labels/test"
  echo "Word timings: <align-dir>/words.ctm (stage 1's, consistent with its phones), else <data-dir>/words.ctm"
  echo "(a corpus that ships its alignments)."
  echo "Options: --questions <hed> --pause-threshold <s> --dv-ctm <ctm>|none"
  exit 1
fi
data=$1
words=$2/words.ctm
dir=$3
[ -f "$words" ] || words=$data/words.ctm
for f in "$data/text" "$data/phones.ctm" "$words" "$questions"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$data/text" "$data/phones.ctm" "$words" "$questions")
[ -f "$data/lexicon.txt" ] && inputs+=("$data/lexicon.txt")  # the front end's pronunciations (stress)
if [ -z "$dv_ctm" ]; then
  dv_ctm=none
  [ -f "$data/dv.ctm" ] && dv_ctm=$data/dv.ctm
fi
if [ "$dv_ctm" != none ]; then
  [ -f "$dv_ctm" ] || { echo "$0: expected file $dv_ctm to exist" >&2; exit 1; }
  inputs+=("$dv_ctm")
fi
. utils/lock.sh "$dir"
if up_to_date --options "$pause_threshold" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir/labels.scp is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.check_questions "$questions"
utils/atomic_write.sh "$dir/questions.hed" < "$questions"
python3 -m vsynth.bin.make_labels --pause-threshold "$pause_threshold" --dv-ctm "$dv_ctm" "$data" "$words" "$dir" \
  2>&1 | tee "$dir/log/make_labels.log"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/labels.scp" "$dir/bad"
utils/mark_done.sh --per-utterance --options "$pause_threshold" --output "$dir/labels.scp" "$dir/.done" "${inputs[@]}"

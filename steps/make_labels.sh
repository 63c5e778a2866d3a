#!/usr/bin/env bash
# Stage 5: contextual labels. Builds the linguistic layer (phrases, words, syllables by maximum onset,
# CMUdict stress) from <data>/{text,phones.ctm} and a word CTM, adds the DV context of <data>/dv.ctm,
# and writes HTS-style full-context labels <exp>/lab/<utt>.lab and <exp>/labels.scp. The question
# file (conf/questions/*.hed) is checked with the project's parser and copied into <exp>.
set -euo pipefail

questions=conf/questions/questions_vsynth.hed
pause_threshold=0.1   # pauses (sp) at least this long (s) split phrases; silences always do
min_fraction=0.95

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <data-dir> <word-ctm> <exp-dir>"
  echo "e.g.: $0 data/test exp/align/test/words.ctm exp/labels/test"
  echo "Options: --questions <hed> --pause-threshold <s>"
  exit 1
fi
data=$1
words=$2
dir=$3
for f in "$data/text" "$data/phones.ctm" "$words" "$questions"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
inputs=("$data/text" "$data/phones.ctm" "$words" "$questions")
[ -f "$data/dv.ctm" ] && inputs+=("$data/dv.ctm")
if utils/up_to_date.sh "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir/labels.scp is up to date; nothing to do"
  exit 0
fi
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
python3 -m vsynth.bin.check_questions "$questions"
cp "$questions" "$dir/questions.hed"
python3 -m vsynth.bin.make_labels --pause-threshold "$pause_threshold" "$data" "$words" "$dir" \
  2>&1 | tee "$dir/log/make_labels.log"
python3 -m vsynth.bin.check_survivors --what "$0" --min-fraction "$min_fraction" \
  "$data/utt2spk" "$dir/labels.scp" "$dir/bad"
touch "$dir/.done"

#!/usr/bin/env bash
# Phone timings from text alone (stage 10's model): labels the front end's untimed phone sequence
# (<data>/untimed, steps/text_frontend.sh) with stage 6's tool, predicts each phone's duration, and
# writes <align>/{phones,words}.ctm and <data>/phones.ctm: what forced alignment (stage 1) gives when
# there is audio.
set -euo pipefail

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <data-dir> <duration-exp-dir> <align-dir>"
  echo "e.g.: $0 data/test_text exp/duration exp/tts/test/align"
  exit 1
fi
data=$1
model=$2/duration.pt
dir=$3
for f in "$data/untimed/phones.ctm" "$data/untimed/words.ctm" "$model"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir" "$data"
inputs=("$data/untimed" "$model")
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
if ! steps/make_labels.sh --dv-ctm none "$data/untimed" "$data/untimed" "$dir/labels_untimed" \
    > "$dir/log/labels_untimed.log" 2>&1; then
  grep "ERROR\|WARNING\|expected" "$dir/log/labels_untimed.log" >&2 || tail -n 20 "$dir/log/labels_untimed.log" >&2
  echo "$0: ERROR: labelling the untimed phones of $data failed; see $dir/log/labels_untimed.log" >&2
  exit 1
fi
python3 -m vsynth.bin.duration predict "$2" "$data/untimed" "$dir/labels_untimed" "$dir" 2>&1 | tee "$dir/log/predict.log"
utils/atomic_write.sh "$data/phones.ctm" < "$dir/phones.ctm"
utils/mark_done.sh --per-utterance --output "$data/phones.ctm" "$dir/.done" "${inputs[@]}"

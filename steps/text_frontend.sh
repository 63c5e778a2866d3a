#!/usr/bin/env bash
# Text front end (src/vsynth/text/): a file of sentences -> a data dir of text only: normalised words
# (numbers, ordinals, years, currency, abbreviations), pronunciations (CMUdict, else the stage-10
# letter-to-sound model), phrase breaks at punctuation, and an untimed phone sequence in <data>/untimed
# for the duration model (steps/time_text.sh). Any bad sentence stops it, named, before it writes.
set -euo pipefail

g2p=exp/g2p/g2p.npz   # letter-to-sound model for words CMUdict lacks
ids=false             # true: each line is "<id> <sentence>"; false: ids <speaker>-<file name>-<line no.>
prefix=               # id prefix of plain lines (default <speaker>-<file name>)
pause_minor=0.15      # shortest pause at a minor break (, ; : -- ...), s
pause_major=0.3       # shortest pause at a major break (. ! ? inside a line), s

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 3 ]; then
  echo "Usage: $0 [options] <sentences.txt> <speaker> <data-dir>"
  echo "e.g.: $0 --ids true data/test/text s1 data/test_text"
  echo "Options: --g2p <npz> --ids true|false --prefix <id-prefix> --pause-minor <s> --pause-major <s>"
  exit 1
fi
sentences=$1
speaker=$2
dir=$3
[ -f "$sentences" ] || { echo "$0: expected file $sentences to exist" >&2; exit 1; }
inputs=("$sentences")
[ -f "$g2p" ] && inputs+=("$g2p")
options="$ids $prefix $pause_minor $pause_major $speaker"
. utils/lock.sh "$dir"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
extra=()
[ -n "$prefix" ] && extra+=(--prefix "$prefix")
python3 -m vsynth.bin.text_frontend --g2p "$g2p" --speaker "$speaker" --ids "$ids" "${extra[@]}" \
  --pause-minor "$pause_minor" --pause-major "$pause_major" "$sentences" "$dir" 2> >(tee "$dir/log/frontend.log" >&2)
echo "$cmdline" > "$dir/cmdline"
utils/mark_done.sh --per-utterance --options "$options" --output "$dir/text" --output "$dir/utt2spk" "$dir/.done" "${inputs[@]}"

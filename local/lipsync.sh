#!/usr/bin/env bash
# Lip sync from audio alone: a recording in, the speaker's animation out, with no transcript and no
# video. --mode acoustic: an acoustic model of stage 8 maps the sound itself to the face (no phones;
# src/vsynth/acoustic, issue 45). Otherwise each recording (any format FFmpeg reads, any sample rate;
# resampled to 16 kHz mono for recognition, muxed into the mp4 as it is) is
# recognised with pocketsphinx's bundled en-us models (steps/recognise.sh: the general language model,
# a JSGF grammar or a word list, or the phone loop, which also takes over where the words are
# unreliable), long recordings cut at pauses into pieces; then the same synthesis as local/animate.sh
# (labels, DVs predicted from the phones, the DNN, the renderer over the speaker background) with the
# audio muxed. A transcript hint (--transcript, or --text for several) skips recognition and aligns
# it instead (local/animate.sh --wav). Run ./run.sh first: it builds every model this uses.
#   local/lipsync.sh [options] <audio>... <out-dir>
#   local/lipsync.sh [options] --list <file> <out-dir>     ("<id> <audio>" lines)
# Writes <out-dir>/<utt>.mp4 (utt: <speaker>-<file name>), <out-dir>/<utt>.png (its contact sheet),
# <out-dir>/text (the recognised transcript; the phone loop's pseudo-words, e.g. b_ih_n, where it was
# used), <out-dir>/{phones.ctm,words.ctm} (the timed phones and words), <out-dir>/{aam,landmarks}.scp,
# <out-dir>/recognition.tsv (per recording: recognition path, fallback and why, word posterior,
# pieces) and the logs in <out-dir>/log. A rerun with the same inputs does nothing.
# e.g. local/lipsync.sh speech.mp3 exp/lipsync/speech
#      local/lipsync.sh --mode grammar --grammar local/grid/grid.jsgf bbaf2n.wav exp/lipsync/grid
set -euo pipefail

mode=auto             # acoustic (the sound itself) | lm | grammar | allphone (recognition: steps/recognise.sh);
                      # auto: stage 12's choice on dev (exp/default_lipsync), else lm
acoustic_model=       # --mode acoustic: exp/acoustic_<name> (default: the one chosen on dev, else blstm)
grammar=              # JSGF grammar of the grammar mode (local/grid/grid.jsgf: GRID's)
words=                # word list of the grammar mode (local/grid/grid_words.txt: GRID's 51 words)
fallback=true         # the phone loop where the words are unreliable
min_confidence=0.0    # lm mode: fall back under this mean word posterior; 0 (only where words fail) was best on
                      # dev (local/asr_tune.sh: no threshold raised the visual correlation)
list=                 # "<id> <audio>" lines instead of audio arguments
transcript=           # what the one recording says: forced alignment instead of recognition
text=                 # "<id> <text>" lines, the transcripts of --list (forced alignment)
system=auto           # exp/dnn_<system>; auto: exp/default_system (best on dev, stage 12), else PHDV_matched
speaker=              # speaker id prefixing the utterance ids (default: the training set's)
max_piece=20          # longest piece recognised at once (s)
max_duration=3600     # longest recording accepted (s)
nj=1                  # rendering jobs
face_motion=exp/aam/face_motion/face_motion.json  # the speaker's head motion and blinks (local/animate.sh)

cmdline="$0 $*"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

usage() {
  echo "Usage: $0 [options] <audio>... <out-dir>"
  echo "       $0 [options] --list <file> <out-dir>"
  echo "e.g.: $0 --mode grammar --grammar local/grid/grid.jsgf bbaf2n.wav exp/lipsync/grid"
  echo "Options: --mode auto|acoustic|lm|grammar|allphone --acoustic-model <name> --grammar <jsgf> --words <file>"
  echo "         --fallback true|false"
  echo "         --min-confidence <p> --list <file> --transcript <text> --text <file> --system <name>"
  echo "         --speaker <id> --max-piece <s> --max-duration <s> --nj <n> --face-motion <json>|\"\""
  exit 1
}
[ $# -ge 1 ] || usage
out=${*: -1}
inputs=("${@:1:$#-1}")
if [ -n "$list" ]; then
  [ ${#inputs[@]} -eq 0 ] || usage
  [ -f "$list" ] || { echo "$0: expected file $list to exist" >&2; exit 1; }
else
  [ ${#inputs[@]} -ge 1 ] || usage
fi
if [ -n "$transcript" ] && { [ -n "$list" ] || [ ${#inputs[@]} -ne 1 ]; }; then
  echo "$0: ERROR: --transcript goes with one recording; give --text with --list" >&2
  exit 1
fi
[ -n "$text" ] && [ -z "$list" ] && { echo "$0: ERROR: --text goes with --list" >&2; exit 1; }
[ "$system" = auto ] && system=$(utils/default_system.sh)
if [ "$mode" = auto ]; then
  chosen=recognise
  [ -f exp/default_lipsync ] && [ -z "$transcript$text" ] && chosen=$(cat exp/default_lipsync)
  case $chosen in
    acoustic:*) mode=acoustic; [ -n "$acoustic_model" ] || acoustic_model=${chosen#acoustic:} ;;
    *) mode=lm ;;
  esac
fi
if [ "$mode" = acoustic ]; then
  [ -n "$transcript$text" ] && { echo "$0: ERROR: --mode acoustic animates the sound itself; a transcript goes with recognition's forced alignment (another --mode)" >&2; exit 1; }
  [ -n "$acoustic_model" ] || acoustic_model=blstm
  [ -f "exp/acoustic_$acoustic_model/.done" ] || { echo "$0: expected exp/acoustic_$acoustic_model to be trained (stage 8: ./run.sh --acoustic-confs)" >&2; exit 1; }
fi
for f in exp/dnn_$system/best.pt exp/aam/model/background.json; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
[ -n "$speaker" ] || speaker=$(cut -d' ' -f1 data/train/spk2utt | head -n 1)

w=$out/work/lipsync
mkdir -p "$w/src" "$out/log"
echo "$cmdline" > "$out/log/cmdline"
put() {  # write stdin to a file, keeping its time when unchanged so that a rerun does nothing
  cat > "$1.new"
  if cmp -s "$1.new" "$1"; then rm "$1.new"; else mv "$1.new" "$1"; fi
}
# The recordings: "<utt> <absolute path>", the utterance named after the file.
abspath() { echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
{
  if [ -n "$list" ]; then
    while read -r id path; do
      [ -n "$id" ] || continue
      [ -n "$path" ] || { echo "$0: ERROR: $list: line '$id' names no audio file" >&2; exit 1; }
      [ -e "$path" ] || { echo "$0: ERROR: $list: $path (of $id) does not exist" >&2; exit 1; }
      echo "$id $(abspath "$path")"
    done < "$list"
  else
    for path in "${inputs[@]}"; do
      [ -e "$path" ] || { echo "$0: ERROR: $path does not exist" >&2; exit 1; }
      name=$(basename "$path")
      echo "$speaker-$(echo "${name%.*}" | tr -c 'A-Za-z0-9_.\n-' '_') $(abspath "$path")"
    done
  fi
} | sort > "$w/src/audio.list.tmp"
dups=$(cut -d' ' -f1 "$w/src/audio.list.tmp" | uniq -d)
[ -z "$dups" ] || { echo "$0: ERROR: two recordings would both be named: $dups (rename one, or give --list)" >&2; exit 1; }
put "$w/src/audio.list" < "$w/src/audio.list.tmp"
rm -f "$w/src/audio.list.tmp"

# Everything the outputs depend on: a rerun with none of it changed does nothing, and keeps the log.
deps=("$w/src/audio.list" "exp/dnn_$system/best.pt" exp/aam/model/aam.npz exp/aam/model/background.json)
while read -r _ path; do deps+=("$path"); done < "$w/src/audio.list"
for f in "$grammar" "$words" "$text"; do [ -n "$f" ] && deps+=("$f"); done
[ "$mode" = acoustic ] && deps+=("exp/acoustic_$acoustic_model/best.pt" "exp/acoustic_$acoustic_model/stats.npz")
request="$mode $fallback $min_confidence $system $speaker $max_piece $max_duration $transcript $acoustic_model"
if [ -f "$out/.done" ] && up_to_date --options "$request" "$out/.lipsync" "${deps[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  listing=$out/text
  [ "$mode" = acoustic ] && listing=$out/recordings
  while read -r u _; do echo "  $out/$u.mp4"; done < "$listing"
  exit 0
fi
finish() { utils/mark_done.sh --options "$request" "$out/.lipsync" "${deps[@]}"; }

log=$out/log/lipsync.log
: > "$log"
echo "lipsync: [1/2] checking and converting the audio to 16 kHz mono"
if ! up_to_date --options "$max_duration" "$w/src/.done" "$w/src/audio.list"; then
  rm -f "$w/src/.done"
  python3 -m vsynth.bin.prepare_audio --max-duration "$max_duration" --wav-dir "$w/wav" "$w/src/audio.list" \
    "$w/src/wav.scp.tmp" "$w/src/bad" >> "$log" 2>&1
  if [ -s "$w/src/bad" ]; then
    while read -r u reason; do echo "$0: ERROR: $u: $reason" >&2; done < "$w/src/bad"
    echo "$0: ERROR: $(wc -l < "$w/src/bad") recording(s) unusable; nothing was written to $out" >&2
    rm -f "$w/src/wav.scp.tmp"
    exit 1
  fi
  put "$w/src/wav.scp" < "$w/src/wav.scp.tmp"
  rm -f "$w/src/wav.scp.tmp"
  awk -v s="$speaker" '{print $1, s}' "$w/src/wav.scp" | put "$w/src/utt2spk"
  utils/mark_done.sh --options "$max_duration" --output "$w/src/wav.scp" "$w/src/.done" "$w/src/audio.list"
fi

if [ "$mode" = acoustic ]; then
  echo "lipsync: [2/2] the acoustic model $acoustic_model: the mouth from the sound itself (no recognition)"
  rm -f "$out/.lipsync" "$out/text" "$out/phones.ctm" "$out/words.ctm" "$out/recognition.tsv"
  python3 -m vsynth.bin.lipsync_sound --nj "$nj" --face-motion "$([ -f "$face_motion" ] && echo "$face_motion")" \
    --model "$acoustic_model" "exp/dnn_$system" "$w/src/wav.scp" "$w/src/audio.list" "$w/sound" 2>&1 | tee -a "$log" |
    grep "^lipsync" || true
  [ -f "$w/sound/aam.scp" ] || { grep -h "ERROR" "$log" >&2 || tail -n 20 "$log" >&2; echo "$0: ERROR: see $log" >&2; exit 1; }
  for f in aam landmarks; do
    cp "$w/sound/$f.ark" "$out/$f.ark"
    utils/atomic_write.sh "$out/$f.scp" sed "s#$(cd "$w/sound" && pwd)/$f.ark#$(cd "$out" && pwd)/$f.ark#" "$w/sound/$f.scp"
  done
  for f in "$w/sound"/*.mp4; do cp "$f" "$out/$(basename "$f").tmp"; mv "$out/$(basename "$f").tmp" "$out/$(basename "$f")"; done
  cut -d' ' -f1 "$w/src/wav.scp" | put "$out/recordings"
  utils/mark_done.sh --options "acoustic $acoustic_model" --output "$out/aam.scp" "$out/.done" "$w/src/wav.scp"
  finish
  echo "$0: animated from the sound (acoustic model $acoustic_model):"
  while read -r u; do echo "  $out/$u.mp4"; done < "$out/recordings"
  exit 0
fi

if [ -n "$transcript" ] || [ -n "$text" ]; then
  echo "lipsync: [2/2] a transcript was given: forced alignment instead of recognition"
  rm -f "$out/.lipsync"   # the outputs are about to change
  if [ -n "$transcript" ]; then
    local/animate.sh --system "$system" --speaker "$speaker" --nj "$nj" --face-motion "$face_motion" --utt "$(cut -d' ' -f1 "$w/src/wav.scp")" \
      --wav "$(cut -d' ' -f2 "$w/src/wav.scp")" --audio-scp "$w/src/audio.list" "$transcript" "$out"
  else
    local/animate.sh --system "$system" --speaker "$speaker" --nj "$nj" --face-motion "$face_motion" --ids true --sentences "$text" \
      --wav-scp "$w/src/wav.scp" --audio-scp "$w/src/audio.list" "$out"
  fi
  finish
  exit 0
fi

opts=(--mode "$mode" --fallback "$fallback" --min-confidence "$min_confidence" --max-piece "$max_piece"
  --max-duration "$max_duration")
[ -n "$grammar" ] && opts+=(--grammar "$grammar")
[ -n "$words" ] && opts+=(--words "$words")
echo "lipsync: [2/2] recognition ($mode$([ -n "$grammar$words" ] && echo ": $grammar$words"))"
# Progress of the pieces, read from the job's log while it runs.
steps/recognise.sh --nj 1 "${opts[@]}" "$w/src" "$w/asr" "$w/data" >> "$log" 2>&1 &
pid=$!
last=
while kill -0 "$pid" 2>/dev/null; do
  sleep 2
  line=$(grep -ho "recognise: .*: piece [0-9]* of [0-9]*.*" "$w/asr/log/recognise.1.log" 2>/dev/null | tail -n 1 || true)
  if [ -n "$line" ] && [ "$line" != "$last" ]; then echo "lipsync:   ${line#recognise: }"; last=$line; fi
done
if ! wait "$pid"; then
  grep -h "ERROR\|WARNING\|expected\|did not come through" "$log" "$w/asr/log/"*.log 2>/dev/null | sort -u >&2 || tail -n 20 "$log" >&2
  echo "$0: ERROR: recognition failed; see $log" >&2
  exit 1
fi
[ ! -s "$w/asr/fallbacks" ] || sed 's/^ */lipsync: /' "$w/asr/fallbacks"
# The mp4s carry the recordings as given (their own sample rate and channels), not the 16 kHz mono
# the recogniser read.
utils/filter_scp.sh "$w/data/text" "$w/src/audio.list" | put "$w/data/audio.scp"
rm -f "$out/.lipsync"   # the outputs are about to change
local/animate.sh --system "$system" --speaker "$speaker" --nj "$nj" --face-motion "$face_motion" --timed "$w/data" "$out"
put "$out/recognition.tsv" < "$w/asr/recognition.tsv"
finish
echo "$0: recognised ($mode):"
while read -r u t; do echo "  $u: $t"; done < "$w/data/text"

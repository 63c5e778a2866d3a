#!/usr/bin/env bash
# Animate sentences nobody filmed: typed text in, an mp4 of the speaker saying each sentence out, with
# its AAM trajectories and landmarks. The same code as the recipe, on a data dir that holds only text:
# the text front end (normalisation, CMUdict, the stage-10 letter-to-sound model, phrase breaks) and
# phone timings from the stage-10 duration model (or, given each sentence's audio, forced alignment,
# stage 1) as stage scripts; then, in one process through vsynth.api over the recipe's models in place
# (the code of `vsynth say` and the HTTP service), phone labels (stage 6), DVs predicted from them
# (stage 5), labels with those DVs, the inputs (stage 7), the network with MLPG (stage 9) and the
# renderer over the speaker background. Run ./run.sh first: it builds every model this uses.
#   local/animate.sh [options] "<sentence>" <out-dir>
#   local/animate.sh [options] --sentences <file> <out-dir>     (one sentence a line)
#   local/animate.sh [options] --timed <data-dir> <out-dir>      (text and phone timings given, e.g. recognised
#                                                                 from audio by local/lipsync.sh)
# Writes <out-dir>/<utt>.mp4 (with the audio muxed when given), <out-dir>/<utt>.png (a contact sheet
# of its phones), <out-dir>/aam.scp (AAM trajectories at the modelling rate), <out-dir>/landmarks.scp (the 34
# landmarks in the background image's pixels), <out-dir>/{text,phones.ctm,words.ctm}, and its logs in
# <out-dir>/log; <out-dir>/work/{text,audio} hold the intermediate files. A rerun with the same inputs
# does nothing.
# e.g. local/animate.sh "The quick brown fox jumps over the lazy dog." exp/say/fox
set -euo pipefail

system=auto           # exp/dnn_<system>: auto (exp/default_system, the no-video network best on dev, stage 12;
                      # PHDV_matched before it exists), PHDV_matched, D (PH), D_blstm_mge, PHDV_matched_blstm_mge, ...
dvs=auto              # predicted | none | auto (predicted where the system has DV inputs)
sentences=            # a file of sentences, one a line, instead of the sentence argument
ids=false             # true: each line of --sentences is "<id> <sentence>"
speaker=              # speaker id prefixing the utterance ids (default: the training set's)
utt=                  # id of the sentence argument (default: <speaker>-say-<hash of the text>)
wav=                  # the sentence argument's audio (any rate or format): phone timings by forced alignment, audio muxed
wav_scp=              # audio of --sentences: "<id> <wav>" lines (with --ids true)
timed=                # a data dir with text, phones.ctm and words.ctm (and wav.scp or audio.scp, muxed): no front end
audio_scp=            # "<id> <file>": the recordings muxed into the mp4s as they are (default: the --wav audio)
g2p=exp/g2p/g2p.npz   # letter-to-sound model (stage 10)
duration=exp/duration # phone duration model (stage 10)
nj=1                  # rendering jobs
face_motion=exp/aam/face_motion/face_motion.json  # the speaker's head motion and blinks over the video
                      # (stage 2; "" for a still head, as the A/B test's videos)
speak=                # espeak: eSpeak NG speaks each sentence (Debian's espeak-ng); the animation is timed
                      # to its audio, which the mp4 carries
voice=en-us           # eSpeak NG's voice (espeak-ng --voices: en-us, en-gb, en-gb-scotland, en-us+f3, ...)
speak_rate=175        # eSpeak NG's rate, words a minute (80-450)
pitch=50              # eSpeak NG's pitch (0-99)
speak_timing=events   # events: the phones as eSpeak timed them; align: its audio force-aligned (stage 1)

cmdline="$0 $*"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

usage() {
  echo "Usage: $0 [options] \"<sentence>\" <out-dir>"
  echo "       $0 [options] --sentences <file> <out-dir>"
  echo "       $0 [options] --timed <data-dir> <out-dir>"
  echo "e.g.: $0 \"Call me at 3 pm on May 5th, 2027!\" exp/say/call"
  echo "Options: --system <name> (default $system) --dvs predicted|none|auto --sentences <file> --ids true|false"
  echo "         --speaker <id> --utt <id> --wav <file> --wav-scp <scp> --timed <data-dir> --g2p <npz> --duration <dir>"
  echo "         --audio-scp <scp> --nj <n> --face-motion <json>|\"\""
  echo "         --speak espeak [--voice en-us] [--speak-rate 175] [--pitch 50] [--speak-timing events|align]"
  exit 1
}
if [ -n "$sentences" ] || [ -n "$timed" ]; then
  [ $# -eq 1 ] || usage
  out=$1
else
  [ $# -eq 2 ] || usage
  text=$1
  out=$2
fi
[ "$system" = auto ] && system=$(utils/default_system.sh)
exp=exp/dnn_$system
for f in "$exp/best.pt" "$exp/input.json" exp/aam/model/background.json exp/dv/dv_model.npz; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh first)" >&2; exit 1; }
done
[ -n "$speaker" ] || speaker=$(cut -d' ' -f1 data/train/spk2utt | head -n 1)
features=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["features"])' "$exp/input.json")
has_dvs=$(python3 -m vsynth.bin.uses_dvs "conf/features/$features.yaml")
[ "$dvs" = auto ] && { [ "$has_dvs" = true ] && dvs=predicted || dvs=none; }
if [ "$dvs" = predicted ] && [ "$has_dvs" = false ]; then
  echo "$0: ERROR: $exp (system $features) was trained without DV inputs; predicted DVs would not change it." >&2
  echo "$0: use --dvs none, or a system with DV features (--system PHDV_matched)" >&2
  exit 1
fi
if [ "$dvs" = none ] && [ "$has_dvs" = true ]; then
  echo "$0: ERROR: $exp (system $features) needs DVs; with no video they can only be predicted (--dvs predicted)" >&2
  exit 1
fi
[ "$dvs" = predicted ] && [ ! -f exp/dvpred/predictor.pt ] && { echo "$0: expected exp/dvpred/predictor.pt (stage 5)" >&2; exit 1; }
if [ -n "$wav" ] && [ -n "$sentences" ]; then
  echo "$0: ERROR: --wav goes with one sentence; give --wav-scp with --sentences" >&2
  exit 1
fi

mode=text   # where the phone timings come from; each has its own work dir, so that switching redoes it
if [ -n "$wav" ] || [ -n "$wav_scp" ]; then mode=audio; fi
if [ -n "$speak" ]; then
  if [ "$speak" != espeak ]; then
    echo "$0: ERROR: --speak $speak: the voice is espeak (eSpeak NG)" >&2
    exit 1
  fi
  if [ "$mode" = audio ] || [ -n "$timed" ]; then
    echo "$0: ERROR: --speak gives the sentences a voice; it goes with typed text, not --wav, --wav-scp or --timed" >&2
    exit 1
  fi
  case $speak_timing in events|align) ;; *) echo "$0: ERROR: --speak-timing events or align, not $speak_timing" >&2; exit 1 ;; esac
  mode=speak_$speak_timing
fi
if [ -n "$timed" ]; then
  mode=timed
  for f in "$timed/text" "$timed/phones.ctm" "$timed/words.ctm"; do
    [ -f "$f" ] || { echo "$0: expected file $f to exist (--timed)" >&2; exit 1; }
  done
fi
w=$out/work/$mode
d=$w/data
mkdir -p "$w" "$out/log"
put() {  # write stdin to a file, keeping its time when unchanged so that a rerun does nothing
  cat > "$1.new"
  if cmp -s "$1.new" "$1"; then rm "$1.new"; else mv "$1.new" "$1"; fi
}
if [ -n "$timed" ]; then
  :
elif [ -z "$sentences" ]; then
  if [ -z "$(echo "$text" | tr -d '[:space:]')" ]; then
    echo "$0: ERROR: the sentence is empty" >&2
    exit 1
  fi
  [ -n "$utt" ] || utt=$speaker-say-$(printf '%s' "$text" | md5sum | cut -c1-8)
  printf '%s %s\n' "$utt" "$(echo "$text" | tr '\n' ' ')" | put "$w/sentence.txt"
  ids=true
  input=$w/sentence.txt
else
  [ -f "$sentences" ] || { echo "$0: expected file $sentences to exist" >&2; exit 1; }
  input=$sentences   # read where it is, so that errors name the user's file and line
fi
# Everything the outputs depend on: a rerun with none of it changed does nothing, and keeps the log.
deps=("$exp/best.pt" "$exp/input.json" exp/aam/model/aam.npz exp/aam/model/background.json)
if [ -n "$timed" ]; then
  for f in text phones.ctm words.ctm wav.scp audio.scp; do [ -f "$timed/$f" ] && deps+=("$timed/$f"); done
else
  deps+=("$input")
  [ -f "$g2p" ] && deps+=("$g2p")
fi
[ "$mode" = text ] && deps+=("$duration/duration.pt")
[ -n "$speak" ] && deps+=("$(command -v espeak-ng || echo /usr/bin/espeak-ng)")
[ -n "$wav" ] && deps+=("$wav")
for f in "$wav_scp" "$audio_scp"; do [ -n "$f" ] && deps+=("$f"); done
[ "$dvs" = predicted ] && deps+=(exp/dvpred/predictor.pt exp/dv/dv_model.npz)
request="$system $dvs $mode $ids $speaker $utt"
[ -n "$speak" ] && request+=" $voice $speak_rate $pitch"
if [ -f "$out/.done" ] && up_to_date --options "$request" "$out/.request" "${deps[@]}"; then
  echo "$0: $out is up to date; nothing to do"
  while read -r u _; do echo "  $out/$u.mp4"; done < "$out/text"
  exit 0
fi
echo "$cmdline" > "$out/log/cmdline"

log=$out/log/animate.log
: > "$log"
touch "$out/log/.start"   # the logs this run writes (nested ones too) are newer: fail() reads them
num_steps=4   # front end, phone timings, synthesis (labels, DVs, network, MLPG), rendering
[ "$mode" = timed ] && num_steps=2
[ "$mode" = speak_align ] && num_steps=5   # front end, speech, alignment, synthesis, rendering
n=0
step() {  # run one stage script into the log, with its progress lines; on failure show its errors
  local what=$1
  shift
  echo "### $*" >> "$log"
  n=$((n + 1))
  echo "animate: [$n/$num_steps] $what"
  local name=$1
  [ "$1" = python3 ] && name=$3   # python3 -m <module>
  "$@" >> "$log" 2>&1 || fail "$name"
}
fail() {  # the cause, from this run's logs (the nested logs of the step too), then where to look
  local logs
  mapfile -t logs < <(find "$out/log" "$w" -name "*.log" -newer "$out/log/.start" 2>/dev/null | sort)
  grep -h "ERROR\|Error\|expected\|did not come through" "$log" "${logs[@]}" 2>/dev/null | sort -u >&2 \
    || tail -n 20 "$log" >&2
  echo "$0: ERROR: failed in $1; see $log" >&2
  exit 1
}
clipped() {  # one line a sentence whose inputs lay outside the models' training range (vsynth.features.generalise)
  local u parts
  while read -r u _; do
    parts=$( { grep -h "WARNING: $u: .* have inputs outside the training range" "$log" || true; } | sort -u | sed -E \
      -e 's/^dnn_synth: /AAM network: /' -e 's/^duration: /duration model: /' \
      -e 's/WARNING: [^:]+: //' -e 's/ have inputs outside the training range//' -e 's/, clipped to it$//' \
      | paste -sd ';' - | sed 's/;/; /g')
    [ -z "$parts" ] || echo "animate: WARNING: $u: inputs outside the models' training range, clipped: $parts" >&2
  done < "$d/text"
}
if [ "$mode" = timed ]; then
  timing="given ($timed)"
  mkdir -p "$d" "$w/align"
  for f in text phones.ctm wav.scp audio.scp utt2spk spk2utt; do
    [ -f "$timed/$f" ] && put "$d/$f" < "$timed/$f"
  done
  [ -f "$d/utt2spk" ] || { awk -v s="$speaker" '{print $1, s}' "$d/text" | put "$d/utt2spk"; }
  [ -f "$d/spk2utt" ] || utils/utt2spk_to_spk2utt.sh "$d/utt2spk" | put "$d/spk2utt"
  put "$w/align/phones.ctm" < "$d/phones.ctm"
  put "$w/align/words.ctm" < "$timed/words.ctm"
else
  step "text front end" steps/text_frontend.sh --ids "$ids" --prefix "$speaker-$(basename "${sentences:-say}" .txt)" \
    --g2p "$g2p" "$input" "$speaker" "$d"
fi
if [ "$mode" = audio ]; then
  if [ -n "$wav" ]; then
    [ -f "$wav" ] || { echo "$0: expected file $wav to exist" >&2; exit 1; }
    echo "$utt $(cd "$(dirname "$wav")" && pwd)/$(basename "$wav")" | put "$d/audio.list"
  else
    [ -f "$wav_scp" ] || { echo "$0: expected file $wav_scp to exist" >&2; exit 1; }
    utils/filter_scp.sh "$d/text" "$wav_scp" | put "$d/audio.list"
    if [ "$(wc -l < "$d/audio.list")" -ne "$(wc -l < "$d/text")" ]; then
      echo "$0: ERROR: $wav_scp lacks the audio of: $(cut -d' ' -f1 "$d/text" | grep -vxFf <(cut -d' ' -f1 "$d/audio.list") | tr '\n' ' ')" >&2
      exit 1
    fi
  fi
  # The recordings as given are muxed (unless --audio-scp names others); the aligner reads them at
  # 16 kHz mono (any rate, channels or format FFmpeg reads: vsynth.bin.prepare_audio, as lip sync does).
  if [ -n "$audio_scp" ]; then utils/filter_scp.sh "$d/text" "$audio_scp" | put "$d/audio.scp"; else put "$d/audio.scp" < "$d/audio.list"; fi
  python3 -m vsynth.bin.prepare_audio --wav-dir "$w/wav" "$d/audio.list" "$w/wav.scp.converted" "$w/bad_audio" >> "$log" 2>&1 ||
    fail vsynth.bin.prepare_audio
  if [ -s "$w/bad_audio" ]; then
    while read -r u reason; do echo "$0: ERROR: $u: $reason" >&2; done < "$w/bad_audio"
    rm -f "$w/wav.scp.converted"
    exit 1
  fi
  put "$d/wav.scp" < "$w/wav.scp.converted"
  rm -f "$w/wav.scp.converted"
  timing="aligned to the audio"
  step "phone timings: forced alignment" steps/align_phones.sh --nj 1 "$d" "$w/align"
elif [ "$mode" = text ]; then
  timing="predicted from the text"
  step "phone timings: duration model" steps/time_text.sh "$d" "$duration" "$w/align"
elif [ -n "$speak" ]; then
  mkdir -p "$w/align"
  what="speech: eSpeak NG $voice"
  [ "$speak_timing" = events ] && what+=", its phone timings"
  step "$what" python3 -m vsynth.bin.speak_data --voice "$voice" --rate "$speak_rate" --pitch "$pitch" \
    --timing "$speak_timing" "$d" "$w/speech" "$w/align"
  if [ "$speak_timing" = align ]; then
    timing="eSpeak NG's speech ($voice), aligned to its audio"
    step "phone timings: forced alignment" steps/align_phones.sh --nj 1 --retry-wide-beams true "$d" "$w/align"
  else
    timing="eSpeak NG's own ($voice)"
  fi
fi
motion=()
if [ -n "$face_motion" ] && [ -f "$face_motion" ]; then
  motion=(--face-motion "$face_motion")
elif [ -n "$face_motion" ] && [ "$face_motion" != exp/aam/face_motion/face_motion.json ]; then
  echo "$0: expected file $face_motion to exist" >&2
  exit 1
fi
titles=$d/text.orig   # the sentences as typed, where the front end kept them
[ -f "$titles" ] || titles=$d/text
# Synthesis and rendering in one process, through the API over the recipe's models in place
# (vsynth.api, the code of vsynth say and the service): labels, DVs, network, MLPG, renders, sheets.
synth=$w/synth/$system
synth_inputs=("$d/text" "$d/phones.ctm" "$w/align/words.ctm" "$exp/best.pt" "$exp/input.json" "$exp/stats.npz"
  exp/aam/model/aam.npz exp/aam/model/background.json exp/dv/dv_model.npz)
for f in lexicon.txt audio.scp wav.scp; do [ -f "$d/$f" ] && synth_inputs+=("$d/$f"); done
[ "$dvs" = predicted ] && synth_inputs+=(exp/dvpred/predictor.pt)
[ ${#motion[@]} -gt 0 ] && synth_inputs+=("$face_motion")
if ! up_to_date --options "$system ${motion[*]}" "$synth/.done" "${synth_inputs[@]}"; then
  rm -rf "$synth"
  echo "### python3 -m vsynth.bin.animate_synth" >> "$log"
  if ! python3 -m vsynth.bin.animate_synth --nj "$nj" "${motion[@]}" --step $((n + 1)) --num-steps "$num_steps" \
      --text "$titles" "$exp" "$d" "$w/align/words.ctm" "$synth" 2>&1 | tee -a "$log" | grep "^animate: \["; then
    fail vsynth.bin.animate_synth
  fi
  [ -f "$synth/aam.scp" ] || fail vsynth.bin.animate_synth
  utils/mark_done.sh --per-utterance --options "$system ${motion[*]}" --output "$synth/aam.scp" "$synth/.done" \
    "${synth_inputs[@]}"
fi
n=$num_steps
clipped

# The outputs beside the logs; redone only when the synthesis or the system changed.
if ! up_to_date --options "$system $mode" "$out/.done" "$synth/.done"; then
  rm -f "$out/.done" "$out/.request"
  for f in aam landmarks; do
    cp "$synth/$f.ark" "$out/$f.ark"
    utils/atomic_write.sh "$out/$f.scp" sed "s#$(cd "$synth" && pwd)/$f.ark#$(cd "$out" && pwd)/$f.ark#" "$synth/$f.scp"
  done
  cp "$d/text" "$out/text"
  cp "$w/align/phones.ctm" "$out/phones.ctm"
  cp "$w/align/words.ctm" "$out/words.ctm"
  for f in "$synth"/*.mp4 "$synth"/*.png; do
    cp "$f" "$out/$(basename "$f").tmp"
    mv "$out/$(basename "$f").tmp" "$out/$(basename "$f")"
  done
  utils/mark_done.sh --options "$system $mode" --output "$out/aam.scp" "$out/.done" "$synth/.done"
fi
utils/mark_done.sh --options "$request" "$out/.request" "${deps[@]}"
num=$(wc -l < "$d/text")
echo "$0: $num sentence(s) -> $out/*.mp4 (system $system, DVs $dvs, phone timings $timing)"
while read -r u _; do
  echo "  $out/$u.mp4  $(cut -d' ' -f2- <<< "$(grep "^$u " "$titles")")"
done < "$d/text"

#!/usr/bin/env bash
# Stage 12: score synthesised AAM streams against the tracked reference of a data dir
# (<data>/feats.scp): <out>/<system>.json per system, <out>/RESULTS.md (the tables of the paper's
# Tables 3 and 5, each system placed by its row of the table of syntheses) and <out>/figure1.png
# (one coefficient over one utterance, with phone boundaries); with --word-train, <out>/words.json
# (a word classifier trained on real tracks, read on each synthesis: src/vsynth/scoring/words.py). With --systems <systems.tsv> and no
# <name>=<feats.scp> arguments it scores every row of the table whose synthesis is finished.
set -euo pipefail

figure_systems=B,C,PHDV   # systems drawn in figure1.png
aam_dir=                  # AAM model dir (aam.npz, background.json): adds the landmark error
asr_dir=                  # recognition scores (<dir>/<mode>/score.json, stage 11) of the rows of recognised phones
systems=                  # the table of syntheses (exp/systems.tsv)
protocol=                 # JSON of the protocol RESULTS.md opens with (corpus, counts, network) ...
corpus=                   # ... or, with this, written here from the corpus, its data dirs (<data>'s siblings
dnn_conf=                 # train, dev) and the DNN config
word_train=               # data dir whose real tracks (feats.scp, words.ctm) train the word classifier ...
word_dev=                 # ... and the one that chooses its shrinkage (RESULTS.md's word accuracy)
word_classes=             # <class> <word> ... per line: its accuracy per word class (local/grid/word_classes.txt)
voices=                   # the acoustic models on other voices (local/acoustic_voices.sh's voices.json), where made
gv=false                  # the DNNs' MLPG with global variance, for the protocol
gv_weight=1

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -lt 2 ] || { [ $# -eq 2 ] && [ -z "$systems" ]; }; then
  echo "Usage: $0 [options] <data-dir> <out-dir> [<system>=<feats.scp> ...]"
  echo "e.g.: $0 --systems exp/systems.tsv --corpus grid --dnn-conf conf/dnn/default.yaml data/test exp/results"
  echo "e.g.: $0 data/test exp/results D=exp/dnn_D/synth/test/feats.scp DV=exp/dnn_DV/synth/test/feats.scp"
  echo "Options: --systems <tsv> --figure-systems <a,b,...> --aam-dir <dir> --asr-dir <dir> --protocol <json>"
  echo "         --corpus <name> --dnn-conf <yaml> --gv true|false --gv-weight <w>"
  echo "         --word-train <data-dir> --word-dev <data-dir> --word-classes <file> --voices <json>"
  exit 1
fi
data=$1
dir=$2
shift 2
items=("$@")
if [ ${#items[@]} -eq 0 ]; then
  done_list=$(python3 -m vsynth.bin.systems select --done true --scp "$systems")
  mapfile -t items <<< "$done_list"
  [ -n "${items[0]}" ] || { echo "$0: no system of $systems has a finished synthesis (stage 9)" >&2; exit 1; }
fi
scps=()
for item in "${items[@]}"; do scps+=("${item#*=}"); done
for f in "$data/feats.scp" "$data/phones.ctm" "${scps[@]}"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
. utils/lock.sh "$dir"
mkdir -p "$dir/log"
extra=()
inputs=("$data/feats.scp" "${scps[@]}")
[ -n "$systems" ] && extra+=(--systems "$systems") && inputs+=("$systems")
[ -n "$aam_dir" ] && extra+=(--aam-dir "$aam_dir") && inputs+=("$aam_dir/aam.npz" "$aam_dir/background.json")
if [ -n "$corpus" ]; then
  sets=$(dirname "$data")
  gv_arg=()
  [ "$gv" = true ] && gv_arg=(--gv-weight "$gv_weight")
  protocol=$dir/protocol.json
  [ -n "$systems" ] && gv_arg+=(--systems "$systems")
  python3 -m vsynth.bin.results_protocol "${gv_arg[@]}" --corpus "$corpus" --dnn-conf "$dnn_conf" \
    --speaker "$(cut -d' ' -f1 "$sets/train/spk2utt" | head -n 1)" --corpus-info "$sets/corpus.json" \
    "train=$sets/train" "dev=$sets/dev" "test=$data" > "$protocol.tmp"
  cmp -s "$protocol.tmp" "$protocol" || mv "$protocol.tmp" "$protocol"   # unchanged: the scores stay up to date
  rm -f "$protocol.tmp"
fi
[ -n "$protocol" ] && extra+=(--protocol "$protocol") && inputs+=("$protocol")
[ -n "$voices" ] && [ -f "$voices" ] && extra+=(--voices "$voices") && inputs+=("$voices")
if [ -n "$word_train" ]; then
  extra+=(--word-train "$word_train" --word-dev "${word_dev:-$word_train}")
  inputs+=("$data/words.ctm")
  for d in "$word_train" "${word_dev:-$word_train}"; do inputs+=("$d/feats.scp" "$d/words.ctm"); done
  [ -n "$word_classes" ] && extra+=(--word-classes "$word_classes") && inputs+=("$word_classes")
fi
if [ -n "$asr_dir" ]; then
  extra+=(--asr-dir "$asr_dir")
  if [ -n "$systems" ]; then
    modes=$(python3 -m vsynth.bin.systems select --timing recognised --done true --columns recognition "$systems")
    for mode in $modes; do inputs+=("$asr_dir/$mode/score.json"); done
  fi
fi
options="figure_systems=$figure_systems systems=${items[*]} words=$word_train,$word_dev,$word_classes"
if up_to_date --options "$options" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
echo "$cmdline" > "$dir/cmdline"
scored=$(cd "$data" && pwd -P)
here=$(pwd -P)
if [ "$scored" != "$here/data/test" ]; then  # not the recipe's test set: the header names the set
  case "$scored" in
    "$here"/data/train|"$here"/data/dev) whose="the recipe's $(basename "$data") set" ;;
    *) whose="not in the recipe's split" ;;
  esac
  extra+=(--scored "$(basename "$data"): $(wc -l < "$data/feats.scp") utterances, $data ($whose)")
fi
python3 -m vsynth.bin.score --phones-ctm "$data/phones.ctm" --figure-systems "$figure_systems" "${extra[@]}" \
  "$data/feats.scp" "$dir" "${items[@]}" 2>&1 | tee "$dir/log/score.log"
utils/mark_done.sh --options "$options" --output "$dir/RESULTS.md" "$dir/.done" "${inputs[@]}"

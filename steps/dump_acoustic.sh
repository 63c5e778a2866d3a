#!/usr/bin/env bash
# Stage 7 for the acoustic models: the log-mel filterbank of each recording of <data-dir> at the
# modelling rate, and (--targets true) its AAM trajectory beside it; --augment true adds the
# config's augmented copies (src/vsynth/acoustic/augment.py). Writes <dir>/{feats,targets}.{ark,scp},
# augment.tsv, utt2num_frames, frame_rate. A finished dump is skipped.
#   steps/dump_acoustic.sh [--targets true] [--augment false] --acoustic-config conf/acoustic/blstm.yaml data/train dump_acoustic/<key>/train
# <key>: python3 -m vsynth.bin.acoustic_key <config> (the settings a dump depends on), which run.sh uses,
# so that acoustic models of the same features and augmentation share one dump.
set -euo pipefail

acoustic_config=
targets=true
augment=false

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ] || [ -z "$acoustic_config" ]; then
  echo "Usage: $0 --acoustic-config <file> [--targets true|false] [--augment true|false] <data-dir> <dump-dir>"
  echo "e.g.: $0 --acoustic-config conf/acoustic/blstm.yaml --augment true data/train dump_acoustic/1a2b3c4d/train"
  exit 1
fi
data=$1
dir=$2
need=("$data/wav.scp")
[ "$targets" = true ] && need+=("$data/feats.scp")
for f in "$acoustic_config" "${need[@]}"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
# What the dump depends on: the data, and the config's features and augmentation (its key; acoustic
# models that differ only in their networks share the dump, whichever config names it)
key=$(python3 -m vsynth.bin.acoustic_key "$acoustic_config")
. utils/lock.sh "$dir"
inputs=("${need[@]}")
opts="targets=$targets augment=$augment dump=$key"
if up_to_date --options "$opts" "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
extra=()
[ "$targets" = true ] && extra+=(--targets)
[ "$augment" = true ] && extra+=(--augment)
python3 -m vsynth.bin.acoustic_dump --config "$acoustic_config" "${extra[@]}" "$data" "$dir" > "$dir/log/dump.log" 2>&1 \
  || { tail -n 20 "$dir/log/dump.log" >&2; exit 1; }
grep "^acoustic_dump:" "$dir/log/dump.log"
outputs=(--output "$dir/feats.scp")
[ "$targets" = true ] && outputs+=(--output "$dir/targets.scp")
utils/mark_done.sh --options "$opts" "${outputs[@]}" "$dir/.done" "${inputs[@]}"

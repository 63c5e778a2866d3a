#!/usr/bin/env bash
# Training noise: how far the shipped systems' scores move when only the DNN's seed changes (its
# initial weights, the order of the batches, the dropout masks). Every comparison of two builds or
# two settings of one network each ("the same within noise", issue 20; the studies' "one seed's
# noise") needs that spread. Each system of --systems ("<feature system>:<dump dir>", dump for
# DVs read off the video, dump_dvpred for predicted ones; default PH, PH+DV and DV on predicted DVs)
# is trained with each seed of --seeds on the build's features, DVs and DV predictor, with
# --dnn-conf otherwise, synthesised from the labels and scored on dev and on test. Seed 0 is the
# build's own (conf/dnn/default.yaml's), so its rows reproduce the build's networks.
# Writes exp/studies/seeds/{RESULTS.md,seeds.png,results.json} and one network per system and seed
# under it; a rerun with more seeds trains only the new ones.
#   local/study_seeds.sh [--nj 2] [--seeds "0 1 2 3 4"] [--systems "D:dump PHDV:dump_dvpred DV:dump_dvpred"]
#                        [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
seeds="0 1 2 3 4"
systems="D:dump PHDV:dump_dvpred DV:dump_dvpred"
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/seeds
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in dump/stats.npz dump/train/ids.scp exp/dv/dv_model.npz data/dev/feats.scp data/test/feats.scp "$dnn_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
mkdir -p "$dir/conf" "$dir/log"
base=$(realpath --relative-to="$dir/conf" "$dnn_conf")
for s in $seeds; do
  [[ "$s" =~ ^[0-9]+$ ]] || { echo "$0: bad --seeds entry '$s' (expected integers >= 0)" >&2; exit 1; }
  printf 'base: %s\nseed: %s\n' "$base" "$s" | utils/atomic_write.sh "$dir/conf/seed$s.yaml"
done
# One line per network, as local/study_networks.sh reads them.
for spec in $systems; do
  system=${spec%%:*}
  d=${spec#*:}
  if [ "$system" = "$spec" ] || [ -z "$system" ] || [ -z "$d" ]; then
    echo "$0: bad --systems entry '$spec' (expected <system>:<dump dir>)" >&2
    exit 1
  fi
  for f in "conf/features/$system.yaml" "$d/stats.npz" "$d/train/ids.scp"; do
    [ -f "$f" ] || { echo "$0: expected file $f to exist (--systems $spec; ./run.sh stages 5 and 7)" >&2; exit 1; }
  done
  name=$system
  [ "$d" = dump_dvpred ] && name=${system}_matched
  for s in $seeds; do
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$system" "$d" conf/features exp/dv "$dir/dnn_${name}_seed$s" "${name}_seed$s" "$s" "$dir/conf/seed$s.yaml"
  done
done > "$dir/networks.list.tmp"
mv "$dir/networks.list.tmp" "$dir/networks.list"
echo "$0: $(wc -l < "$dir/networks.list") networks ($systems; seeds $seeds) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report seeds --frame-rate "$(cat dump/train/frame_rate)" "$dir/networks.list" \
  "$dnn_conf" "$dir"

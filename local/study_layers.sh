#!/usr/bin/env bash
# The network-size study of issue 14 (the seed's Table 4, section 5.3: "the number of hidden layers
# was varied from 1 to 5 and the number of units from 512 to 3000"; it found 5 x 3000 best): the
# PHDV system with --layers x --units tanh units, everything else as --dnn-conf, each network
# trained afresh with the same seed and scored on dev and on test. The seed's PH+DV read its DVs
# off each test video (an oracle); this study's PHDV is the one without video: trained and tested
# on predicted DVs ("matched", dump_dvpred). Choose on dev; test is reported beside it.
#
# The epoch budget is per width (--epochs "<units>:<max epochs> ..."), stated in the table: on
# 2 CPU cores a 5 x 3000 network takes about 20 min an epoch, so the small networks train in full
# (the default's 12 epochs with early stopping) and the large ones for a fixed number of epochs.
# The dev loss after the first epoch, which every network has, compares all at the same budget.
# A larger budget later resumes each network from its last epoch (train_dnn.sh --resume): nothing
# is trained again. Networks are trained largest first, --nj at once, one torch thread each.
# Writes exp/studies/layers/{RESULTS.md,layers.png,results.json} and one network per size under it.
#   local/study_layers.sh [--nj 2] [--layers "1 2 3 4 5"] [--units "512 1024 2048 3000"]
#                         [--epochs "512:12 1024:2 2048:1 3000:1"] [--system PHDV]
#                         [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
layers="1 2 3 4 5"
units="512 1024 2048 3000"
epochs="512:12 1024:2 2048:1 3000:1"
system=PHDV
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/layers
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in dump/stats.npz dump/train/ids.scp exp/dv/dv_model.npz data/dev/feats.scp data/test/feats.scp \
         "conf/features/$system.yaml" "$dnn_conf"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
d=dump
[ "$(python3 -m vsynth.bin.uses_dvs "conf/features/$system.yaml")" = true ] && d=dump_dvpred
[ -f "$d/stats.npz" ] || { echo "$0: $system needs $d (./run.sh stages 5 and 7)" >&2; exit 1; }
budget() {  # the epoch budget of a width, from --epochs
  local e
  for e in $epochs; do
    [ "${e%%:*}" = "$1" ] && { echo "${e#*:}"; return 0; }
  done
  echo "$0: --epochs \"$epochs\" gives no budget for $1 units" >&2
  return 1
}
mkdir -p "$dir/conf" "$dir/log"
base=$(realpath --relative-to="$dir/conf" "$dnn_conf")
# One line per network, as local/study_networks.sh reads them, the costliest first (the weights of
# the hidden layers: layers x units^2), so that --nj jobs finish together.
for l in $layers; do
  for u in $units; do
    [[ "$l" =~ ^[1-9][0-9]*$ && "$u" =~ ^[1-9][0-9]*$ ]] || { echo "$0: bad --layers/--units: $l x $u" >&2; exit 1; }
    n=$(budget "$u")
    [[ "$n" =~ ^[1-9][0-9]*$ ]] || { echo "$0: --epochs: bad budget '$n' for $u units" >&2; exit 1; }
    conf=$dir/conf/${l}x$u.yaml
    printf 'base: %s\nhidden_layers: %s\nhidden_units: %s\nmax_epochs: %s\n' "$base" "$l" "$u" "$n" \
      | utils/atomic_write.sh "$conf"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$((l * u * u + 300 * u))" "$system" "$d" conf/features exp/dv \
      "$dir/dnn_${system}_${l}x$u" "${system}_${l}x$u" "${l}x$u" "$conf"
  done
done | sort -t $'\t' -k1,1nr | cut -f2- > "$dir/networks.list.tmp"
mv "$dir/networks.list.tmp" "$dir/networks.list"
echo "$0: $(wc -l < "$dir/networks.list") networks ($system, $layers layers x $units units; epochs $epochs) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report layers --frame-rate "$(cat dump/train/frame_rate)" "$dir/networks.list" \
  "$dnn_conf" "$dir"

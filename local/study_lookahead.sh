#!/usr/bin/env bash
# The look-ahead study of issue 43: the streaming system (conf/features/D_stream.yaml, PH's inputs)
# at look-aheads of 40, 80, 160 and 320 ms (--lookaheads), each trained afresh on the dumps of
# ./run.sh on its inputs bounded by its look-ahead (the bound is applied as the frames are loaded:
# nothing is dumped again) and synthesised with its stream's sliding-window MLPG, beside system D
# offline (the same inputs and network on the whole utterance), trained afresh the same way. The
# MLPG takes blocks and a look-ahead of a quarter of each look-ahead, at most 40 ms each (160 ms:
# the shipped split, 70 ms to the MLPG, 90 to the inputs). Scored on dev and test; choose on dev.
# Writes exp/studies/lookahead/{RESULTS.md,lookahead.png,results.json}.
# Time on GRID s1, 2 cores: about 1.5 min a network (5 networks: about 8 min).
#   local/study_lookahead.sh [--nj 2] [--lookaheads "40 80 160 320"] [--dnn-conf conf/dnn/default.yaml]
set -euo pipefail

nj=2
lookaheads="40 80 160 320"
dnn_conf=conf/dnn/default.yaml
dir=exp/studies/lookahead
. ./cmd.sh
. ./path.sh
. utils/parse_options.sh

for f in dump/stats.npz dump/train/ids.scp exp/dv/dv_model.npz data/dev/feats.scp data/test/feats.scp "$dnn_conf" \
  conf/features/D_stream.yaml conf/features/D.yaml; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist (run ./run.sh to stage 8 first)" >&2; exit 1; }
done
mkdir -p "$dir/log" "$dir/conf/offline"
rate=$(cat dump/train/frame_rate)
utils/atomic_write.sh "$dir/conf/offline/D.yaml" < conf/features/D.yaml
: > "$dir/networks.list"
printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' D dump "$dir/conf/offline" exp/dv "$dir/dnn_D_offline" D_offline offline >> "$dir/networks.list"
for ms in $lookaheads; do
  conf=$dir/conf/l$ms
  mkdir -p "$conf"
  mlpg=$(python3 -c "print(min(40.0, $ms / 4))")
  { grep -v -e '^lookahead_ms:' -e '^mlpg_lookahead_ms:' -e '^mlpg_block_ms:' conf/features/D_stream.yaml
    echo "lookahead_ms: $ms"; echo "mlpg_lookahead_ms: $mlpg"; echo "mlpg_block_ms: $mlpg"
  } | utils/atomic_write.sh "$conf/D_stream.yaml"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' D_stream dump "$conf" exp/dv "$dir/dnn_D_stream_l$ms" "D_stream_l$ms" "$ms" >> "$dir/networks.list"
done
echo "$0: $(wc -l < "$dir/networks.list") networks (D offline, D_stream at $lookaheads ms, $rate fps) on $nj cores -> $dir"
local/study_networks.sh --nj "$nj" --report lookahead --frame-rate "$rate" "$dir/networks.list" "$dnn_conf" "$dir"

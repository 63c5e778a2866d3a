#!/usr/bin/env bash
# Stage 0: prepare <data>/{train,dev,test} from the named corpus (local/corpus.sh resolves "auto")
# and record its name in <data>/corpus. A data dir of another corpus is never overwritten.
set -euo pipefail

nj=4
cmd=utils/run_local.sh
speaker=s1                       # GRID speaker
synthetic_num_utts=              # size of the synthetic corpus (default: its config's)
synthetic_seed=                  # seed of the synthetic corpus (default: its config's)
synthetic_conf=conf/synthetic.yaml

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <grid|synthetic> <data-dir>"
  echo "e.g.: $0 --nj 4 grid data"
  echo "Options: --nj <n> --cmd <cmd> --speaker <id> --synthetic-num-utts <n> --synthetic-seed <n> --synthetic-conf <yaml>"
  exit 1
fi
corpus=$1
data=$2

mkdir -p "$data"
if [ -f "$data/corpus" ]; then
  have=$(cat "$data/corpus")
  [ "$have" = synth ] && have=synthetic
  if [ "$have" != "$corpus" ]; then
    echo "$0: $data/ holds the $have corpus; move $data/ and exp/ away to prepare $corpus" >&2
    exit 1
  fi
fi
case "$corpus" in
  grid)
    local/grid/download.sh --speaker "$speaker" --mirror "$GRID_MIRROR" "$GRID"
    local/grid/data_prep.sh --nj "$nj" --cmd "$cmd" --speaker "$speaker" "$GRID" "$data"
    ;;
  synthetic)
    local/synthetic/data_prep.sh --nj "$nj" --cmd "$cmd" --num-utts "$synthetic_num_utts" \
      --seed "$synthetic_seed" --generator-config "$synthetic_conf" "$SYNTHETIC_CACHE" "$data"
    ;;
  *) echo "$0: unknown corpus '$corpus' (expected grid or synthetic)" >&2; exit 1 ;;
esac
echo "$corpus" > "$data/corpus.tmp"
mv "$data/corpus.tmp" "$data/corpus"

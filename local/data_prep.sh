#!/usr/bin/env bash
# Stage 0: prepare <data>/{train,dev,test} from the named corpus (local/corpus.sh resolves "auto")
# and record what was prepared: its name in <data>/corpus and, in <data>/corpus.json, the corpus,
# speaker, root, split protocol and video format that every report names. A data dir of another
# corpus or speaker is never overwritten: each speaker builds in a recipe dir of its own
# (utils/new_recipe.sh).
set -euo pipefail

nj=4
cmd=utils/run_local.sh
speaker=                         # GRID: s1 unless given; generic: the corpus folder's name unless given
corpus_dir=                      # the generic corpus' folder
test_list=                       # test ids (GRID: default local/grid/test_ids/<speaker>.txt)
dev_list=                        # dev ids (generic corpus)
test_fraction=0.1                # generic corpus without a test list
dev_fraction=0.1                 # share for dev
split_seed=0                     # seed of the split
synthetic_num_utts=              # size of the synthetic corpus (default: its config's)
synthetic_seed=                  # seed of the synthetic corpus (default: its config's)
synthetic_conf=conf/synthetic.yaml

echo "$0 $*"
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <grid|synthetic|generic> <data-dir>"
  echo "e.g.: $0 --nj 4 grid data"
  echo "Options: --nj <n> --cmd <cmd> --speaker <id> --corpus-dir <dir> --test-list <file> --dev-list <file>"
  echo "         --test-fraction <f> --dev-fraction <f> --split-seed <n>"
  echo "         --synthetic-num-utts <n> --synthetic-seed <n> --synthetic-conf <yaml>"
  exit 1
fi
corpus=$1
data=$2

case "$corpus" in
  grid) speaker=${speaker:-s1} ;;
  generic)
    [ -d "$corpus_dir" ] || { echo "$0: the corpus directory '$corpus_dir' (--corpus-dir) does not exist" >&2; exit 1; }
    speaker=${speaker:-$(basename "$(cd "$corpus_dir" && pwd)")}
    ;;
  synthetic)
    [ -z "$speaker" ] || { echo "$0: --speaker applies to GRID and generic corpora, not the synthetic one" >&2; exit 1; }
    ;;
  *) echo "$0: unknown corpus '$corpus' (expected grid, synthetic or generic)" >&2; exit 1 ;;
esac

mkdir -p "$data"
if [ -f "$data/corpus" ]; then
  have=$(cat "$data/corpus")
  if [ "$have" != "$corpus" ]; then
    echo "$0: $data/ holds the $have corpus; move $data/ and exp/ away to prepare $corpus," \
      "or build it in a recipe dir of its own (utils/new_recipe.sh <dir>)" >&2
    exit 1
  fi
fi
if [ -f "$data/corpus.json" ] && [ -n "$speaker" ]; then
  had=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["speaker"])' "$data/corpus.json")
  if [ "$had" != "$speaker" ]; then
    echo "$0: $data/ holds speaker $had of the $corpus corpus; build speaker $speaker in a recipe dir" \
      "of its own (utils/new_recipe.sh <dir>), so that the two speakers' data, AAMs and models do not mix" >&2
    exit 1
  fi
fi
case "$corpus" in
  grid)
    grid=${GRID:-downloads/grid}
    [ -z "${GRID:-}" ] || [ -d "$GRID" ] || { echo "$0: GRID=$GRID (db.sh or the environment) does not exist" >&2; exit 1; }
    local/grid/download.sh --speaker "$speaker" --mirror "$GRID_MIRROR" "$grid"
    local/grid/data_prep.sh --nj "$nj" --cmd "$cmd" --speaker "$speaker" --test-list "$test_list" \
      --dev-fraction "$dev_fraction" --seed "$split_seed" "$grid" "$data"
    ;;
  generic)
    local/generic/data_prep.sh --nj "$nj" --cmd "$cmd" --speaker "$speaker" --test-list "$test_list" \
      --dev-list "$dev_list" --test-fraction "$test_fraction" --dev-fraction "$dev_fraction" --seed "$split_seed" \
      "$corpus_dir" "$data"
    ;;
  synthetic)
    local/synthetic/data_prep.sh --nj "$nj" --cmd "$cmd" --num-utts "$synthetic_num_utts" \
      --seed "$synthetic_seed" --generator-config "$synthetic_conf" "$SYNTHETIC_CACHE" "$data"
    ;;
esac
utils/atomic_write.sh "$data/corpus.json" python3 -m vsynth.bin.corpus_info "$corpus" "$data"
echo "$corpus" > "$data/corpus.tmp"
mv "$data/corpus.tmp" "$data/corpus"
echo "$0: $(python3 -m vsynth.bin.corpus_info --line "$corpus" "$data")"

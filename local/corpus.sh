#!/usr/bin/env bash
# Which corpus the recipe runs on; prints "grid" or "synthetic" (messages go to stderr).
#   auto       the corpus stage 0 prepared (<data>/corpus) when the run starts after stage 0;
#              else GRID where $GRID holds it or it can be linked from $GRID_MIRROR or downloaded
#              (db.sh; the attempt is logged to <data>/../exp/log/grid_download.log); else the
#              embedded synthetic corpus
#   grid | synthetic   as named; "synth" is the old name of "synthetic" and still accepted
set -euo pipefail

speaker=s1
stage=0
download_log=exp/log/grid_download.log

. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [--speaker s1] [--stage N] [--download-log <file>] <grid|synthetic|auto> <data-dir>" >&2
  exit 1
fi
corpus=$1
data=$2

if [ "$corpus" = synth ]; then
  echo "$0: --corpus synth is deprecated; use --corpus synthetic" >&2
  corpus=synthetic
fi
if [ "$corpus" = auto ] && [ -f "$data/corpus" ] && [ "$stage" -gt 0 ]; then
  corpus=$(cat "$data/corpus")
  [ "$corpus" = synth ] && corpus=synthetic  # data dirs prepared before the rename
fi
if [ "$corpus" = auto ]; then
  mkdir -p "$(dirname "$download_log")"
  if [ -d "$GRID/video" ] && [ -d "$GRID/align" ]; then
    corpus=grid
  elif local/grid/download.sh --speaker "$speaker" --mirror "$GRID_MIRROR" "$GRID" > "$download_log" 2>&1; then
    corpus=grid
  else
    echo "$0: GRID is not at GRID=$GRID (db.sh) and could not be downloaded (see $download_log);" \
      "falling back to the embedded synthetic corpus" >&2
    corpus=synthetic
  fi
fi
case "$corpus" in
  grid|synthetic) echo "$corpus" ;;
  *) echo "$0: unknown corpus '$corpus' (expected grid, synthetic or auto)" >&2; exit 1 ;;
esac

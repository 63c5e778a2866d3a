#!/usr/bin/env bash
# Which corpus the recipe runs on; prints "grid", "synthetic" or "generic" (messages go to stderr).
#   auto       the corpus stage 0 prepared (<data>/corpus) when the run starts after stage 0;
#              else the generic corpus when --corpus-dir is given; else GRID where $GRID (db.sh)
#              holds the speaker or it can be linked from $GRID_MIRROR or downloaded (the attempt
#              is logged to exp/log/grid_download.log); else, and only when the user set neither
#              GRID nor --speaker, the embedded synthetic corpus. A GRID path or speaker the user
#              set that cannot be found is an error, never a silent run on another corpus.
#   grid | synthetic | generic   as named
set -euo pipefail

speaker=        # the speaker the user asked for (empty: the corpus' default)
corpus_dir=     # the generic corpus' folder
stage=0
download_log=exp/log/grid_download.log

. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [--speaker <id>] [--corpus-dir <dir>] [--stage N] [--download-log <file>] <grid|synthetic|generic|auto> <data-dir>" >&2
  exit 1
fi
corpus=$1
data=$2

if [ "$corpus" = auto ] && [ -f "$data/corpus" ] && [ "$stage" -gt 0 ]; then
  corpus=$(cat "$data/corpus")
fi
if [ "$corpus" = auto ] && [ -n "$corpus_dir" ]; then
  corpus=generic
fi
if [ "$corpus" = grid ] || [ "$corpus" = auto ]; then
  if [ -n "${GRID:-}" ] && [ ! -d "$GRID" ]; then
    echo "$0: ERROR: GRID=$GRID (db.sh or the environment) does not exist; set it to the GRID root" \
      "(one folder per speaker, or s1's video/ and align/), or leave it empty to use downloads/grid" >&2
    exit 1
  fi
fi
if [ "$corpus" = auto ]; then
  grid=${GRID:-downloads/grid}
  mkdir -p "$(dirname "$download_log")"
  if local/grid/speaker_root.sh "$grid" "${speaker:-s1}" > /dev/null 2>&1; then
    corpus=grid
  elif local/grid/download.sh --speaker "${speaker:-s1}" --mirror "$GRID_MIRROR" "$grid" > "$download_log" 2>&1; then
    corpus=grid
  elif [ -n "${GRID:-}" ] || [ -n "$speaker" ]; then
    why=$(local/grid/speaker_root.sh "$grid" "${speaker:-s1}" 2>&1 || true)
    echo "$0: ERROR: ${why#*: }; nor could it be linked from GRID_MIRROR=$GRID_MIRROR or downloaded" \
      "(see $download_log). Set GRID (db.sh or the environment) to the GRID root, or run --corpus synthetic." >&2
    exit 1
  else
    echo "$0: GRID is not at $grid (GRID is unset in db.sh) and could not be linked or downloaded" \
      "(see $download_log); falling back to the embedded synthetic corpus" >&2
    corpus=synthetic
  fi
fi
case "$corpus" in
  grid|synthetic) echo "$corpus" ;;
  generic)
    if [ "$stage" -gt 0 ]; then echo generic; exit 0; fi   # stage 0 is not run: its folder is not read
    if [ -z "$corpus_dir" ]; then
      echo "$0: --corpus generic needs --corpus-dir <folder of videos and transcripts>" >&2
      exit 1
    fi
    [ -d "$corpus_dir" ] || { echo "$0: ERROR: the corpus directory $corpus_dir (--corpus-dir) does not exist" >&2; exit 1; }
    echo generic
    ;;
  *) echo "$0: unknown corpus '$corpus' (expected grid, synthetic, generic or auto)" >&2; exit 1 ;;
esac

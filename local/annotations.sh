#!/usr/bin/env bash
# Prints the directory of hand-made landmark annotations (<utt>_<frame>.pts) that the prepared
# corpus ships, for stage 2 to use before any automatic landmarking; prints nothing where it
# ships none (GRID).
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "Usage: $0 <data-dir>" >&2
  exit 1
fi
data=$1
if [ -f "$data/local/synthetic/corpus_root" ]; then
  echo "$(cat "$data/local/synthetic/corpus_root")/pts"
fi

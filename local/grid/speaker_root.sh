#!/usr/bin/env bash
# Prints where one GRID speaker's video/ and align/ are under a GRID root: <grid>/<speaker>/ (the
# corpus' own layout, one folder per speaker), or for s1 also <grid>/ itself (the flat layout of a
# one-speaker copy such as ../shared/corpora/grid_s1). Fails, saying what it looked for, otherwise.
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "Usage: $0 <grid-root> <speaker>" >&2
  exit 1
fi
grid=$1
speaker=$2
if ! [[ "$speaker" =~ ^s[0-9]+$ ]]; then
  echo "$0: '$speaker' is not a GRID speaker id (s1, s2, ..., s34)" >&2
  exit 1
fi
has_corpus() { [ -d "$1/video" ] && [ -d "$1/align" ] && [ -n "$(ls -A "$1/align")" ]; }
if has_corpus "$grid/$speaker"; then
  echo "$grid/$speaker"
elif [ "$speaker" = s1 ] && has_corpus "$grid"; then
  echo "$grid"
else
  flat=""
  has_corpus "$grid" && flat=" ($grid/video and $grid/align are taken to be s1's)"
  echo "$0: GRID speaker $speaker is not in $grid: expected $grid/$speaker/video and $grid/$speaker/align$flat" >&2
  exit 1
fi

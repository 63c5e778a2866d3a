#!/usr/bin/env bash
# Prints the frame rate of the stream of a feats.scp: the frame_rate file beside it (a data dir's,
# or a synthesis dir's); a stream without one is refused (every stage writes it).
# vsynth.data.datadir.stream_rate is the same rule in Python.
#   utils/stream_rate.sh <feats.scp>
[ $# -eq 1 ] || { echo "Usage: $0 <feats.scp>" >&2; exit 2; }
f=$(dirname "$1")/frame_rate
[ -f "$f" ] || { echo "$0: $f: missing beside $(basename "$1"): written by an older vsynth; rerun the stage that made it" >&2; exit 1; }
read -r rate < "$f" || { echo "$0: cannot read $f" >&2; exit 1; }
echo "$rate"

#!/usr/bin/env bash
# Kaldi-compatible interface; the work is done by python -m vsynth.bin.split_data (see its --help).
. "$(dirname "${BASH_SOURCE[0]}")/../path.sh"
exec python3 -m vsynth.bin.split_data "$@"

#!/usr/bin/env bash
# Kaldi-compatible interface; the work is done by python -m vsynth.bin.validate_data_dir (see its --help).
. "$(dirname "${BASH_SOURCE[0]}")/../path.sh"
exec python3 -m vsynth.bin.validate_data_dir "$@"

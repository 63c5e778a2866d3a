#!/usr/bin/env bash
# The system local/animate.sh and local/lipsync.sh use when asked for --system auto: the one stage 12
# chose on dev (steps/choose_system.sh writes <file>, default exp/default_system), else PHDV_matched
# (the seed's best no-video network) where no choice has been made yet.
#   utils/default_system.sh [<file>]
set -euo pipefail
file=${1:-exp/default_system}
if [ -s "$file" ]; then
  cat "$file"
else
  echo PHDV_matched
fi

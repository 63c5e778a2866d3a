# shellcheck shell=bash
# Sourced by run.sh and every steps/ script: the environment of the recipe.
# shellcheck disable=SC2155
export VSYNTH_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ -f "$VSYNTH_ROOT/.venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  . "$VSYNTH_ROOT/.venv/bin/activate"
fi
export PATH="$VSYNTH_ROOT/utils:$PATH"
export LC_ALL=C
export PYTHONUNBUFFERED=1
export PYTHONIOENCODING=UTF-8

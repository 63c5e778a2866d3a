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
# The recipe starts its Python tools thousands of times (every step's check is one): compiled modules
# are kept (__pycache__, git-ignored) even where the environment says not to write them, which cost
# a no-op rerun of a GRID build 14 s of compiling (tests/bench/noop_rerun.sh).
unset PYTHONDONTWRITEBYTECODE

#!/usr/bin/env bash
# The test command: set up .venv (pinned requirements), then run pytest, which also runs shellcheck
# on every shell script. Extra arguments go to pytest, e.g. tests/run.sh -k synth
# GRID-dependent tests use the corpus where db.sh or ../shared/corpora/grid_s1 has it, else skip.
# The test files run on $VSYNTH_TEST_JOBS processes (default 2; pytest-xdist, a file's tests in one
# process); VSYNTH_TEST_JOBS=0 runs them in this one, e.g. to debug with pdb.
set -euo pipefail
cd "$(dirname "$0")/.."
utils/setup_env.sh
utils/setup_browser.sh   # headless Chromium for the A/B test's browser tests
utils/setup_tools.sh --exports true   # eSpeak NG; Blender and the glTF-Validator for the export tests
utils/setup_slurm.sh --install || echo "tests/run.sh: no Slurm: its tests will skip"  # the Slurm backend's tests
. ./path.sh
. ./db.sh
jobs=${VSYNTH_TEST_JOBS:-2}
parallel=(-n "$jobs" --dist loadfile)
[ "$jobs" = 0 ] && parallel=()
exec python -m pytest -q -rs "${parallel[@]}" tests "$@"

#!/usr/bin/env bash
# The test command: set up .venv (pinned requirements), then run pytest, which also runs shellcheck
# on every shell script. Extra arguments go to pytest, e.g. tests/run.sh -k synth
# GRID-dependent tests use the corpus where db.sh or ../shared/corpora/grid_s1 has it, else skip.
set -euo pipefail
cd "$(dirname "$0")/.."
utils/setup_env.sh
utils/setup_browser.sh   # headless Chromium for the A/B test's browser tests
utils/setup_tools.sh --exports true   # eSpeak NG; Blender and the glTF-Validator for the export tests
utils/setup_slurm.sh --install || echo "tests/run.sh: no Slurm: its tests will skip"  # the Slurm backend's tests
. ./path.sh
. ./db.sh
exec python -m pytest -q -rs tests "$@"

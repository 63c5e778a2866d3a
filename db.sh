# shellcheck shell=bash
# Corpus locations. Override from the environment, e.g. GRID=/data/grid_s1 ./run.sh
export GRID="${GRID:-downloads/grid}"
# Where the embedded synthetic corpus is generated (stage 0 of --corpus synthetic); SYNTH_CACHE is
# its old name and still honoured.
export SYNTHETIC_CACHE="${SYNTHETIC_CACHE:-${SYNTH_CACHE:-downloads/synthetic}}"
# A local copy of GRID that stage 0 links to $GRID instead of downloading, where it exists.
export GRID_MIRROR="${GRID_MIRROR:-../shared/corpora/grid_s1}"

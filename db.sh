# shellcheck shell=bash
# Corpus locations. Override from the environment, e.g. GRID=/data/grid ./run.sh
# GRID: the GRID root, one folder per speaker (<GRID>/s2/{video,align}; for s1 also the flat
# <GRID>/{video,align}). Left empty, stage 0 uses downloads/grid, linking GRID_MIRROR or downloading
# there, and --corpus auto falls back to the synthetic corpus when that fails; once set, it must hold
# the speaker asked for.
export GRID="${GRID:-}"
# Where the embedded synthetic corpus is generated (stage 0 of --corpus synthetic).
export SYNTHETIC_CACHE="${SYNTHETIC_CACHE:-downloads/synthetic}"
# A local copy of GRID (a GRID root, or a flat copy of s1) that stage 0 links into downloads/grid
# instead of downloading, where it holds the speaker.
export GRID_MIRROR="${GRID_MIRROR:-../shared/corpora/grid_s1}"
# false: never try to download GRID (an offline machine; stage 0 then says so at once).
export GRID_DOWNLOAD="${GRID_DOWNLOAD:-true}"

#!/usr/bin/env bash
# The noise of whole builds (issue 40): the same code built again with other upstream seeds (the AAM's
# frame sample and k-means, stage 2; the DV k-means, stage 4; the DV predictor, stage 5), so that a
# claim about two systems holds beyond what a rebuild moves, not only beyond the networks' own seeds
# (local/study_seeds.sh). Each seed of --seeds is a fresh clone of this recipe's committed code in
# <root>/seed<s> (its own .venv), configs that take the shipped ones as their base and change the seed
# (<root>/seed<s>/conf/upstream/), and a default ./run.sh with them and with PH+DV's sequence model
# (--seq-systems "D PHDV", which the default no longer trains; --run-opts are added; the corpus through
# db.sh as usual). Seed 0 is the shipped configs: give --with-build <dir> to use a finished default
# build as its row (one built with --seq-systems "D PHDV" for PHDV_matched_blstm_mge's row). A build
# that finished is not run again. Then the report over the builds: per system of --systems, its test
# (and dev, where scored) correlation, RMSE and RMSE with means removed in each build, their mean,
# standard deviation and range, and each system's paired difference from --against (default D) build
# by build: <root>/RESULTS.md, results.json.
# About 30 minutes a build on 2 cores (docs/speed.md).
#   local/study_builds.sh [--seeds "1 2"] [--with-build <dir>] [--systems "D PHDV_matched HSMM ..."]
#                         [--against D] [--run-opts "..."] <root>
set -euo pipefail

seeds="1 2"
with_build=
systems="D PHDV_matched DV_matched HSMM D_blstm_mge PHDV_matched_blstm_mge D_text D_blstm_mge_text"
run_opts=
against=D
. ./path.sh
. utils/parse_options.sh

if [ $# -ne 1 ]; then
  echo "Usage: $0 [--seeds \"1 2\"] [--with-build <dir>] [--systems \"...\"] [--run-opts \"...\"] <root>"
  echo "e.g.: $0 --with-build . --seeds \"1 2\" /work/builds"
  exit 1
fi
root=$1
git rev-parse --verify -q HEAD > /dev/null || { echo "$0: run it in the recipe's git checkout" >&2; exit 1; }
[ -z "$(git status --porcelain --untracked-files=no)" ] ||
  echo "$0: note: uncommitted changes are not in the builds (each is a clone of HEAD, $(git rev-parse --short HEAD))"
mkdir -p "$root"
src=$(pwd)
# --run-opts split as the shell splits words (a path with a space quoted inside it)
opts_list=$(python3 -c '
import shlex, sys
try:
    print("\n".join(shlex.split(sys.argv[1])))
except ValueError as e:
    sys.exit(f"{sys.argv[2]}: --run-opts {sys.argv[1]!r}: {e}")' "$run_opts" "$0")
mapfile -t opts < <([ -z "$opts_list" ] || echo "$opts_list")
builds=()
[ -n "$with_build" ] && builds+=("seed0=$(realpath "$with_build")")
for s in $seeds; do
  [[ "$s" =~ ^[1-9][0-9]*$ ]] || { echo "$0: bad --seeds entry '$s' (integers >= 1; seed 0 is --with-build)" >&2; exit 1; }
  b=$(realpath -m "$root/seed$s")
  builds+=("seed$s=$b")
  if [ -f "$b/exp/results/.done" ] && [ -f "$b/.study_builds_done" ]; then
    echo "$0: $b is built; nothing to do"
    continue
  fi
  [ -d "$b/.git" ] || git clone -q "$src" "$b"
  git -C "$b" fetch -q "$src" HEAD && git -C "$b" checkout -q FETCH_HEAD
  cp db.sh "$b/db.sh"   # where the corpus is on this machine
  mkdir -p "$b/conf/upstream"
  for c in aam dv dvpred; do
    printf 'base: ../%s.yaml\nseed: %s\n' "$c" "$s" > "$b/conf/upstream/$c.yaml"
  done
  echo "$0: building seed $s in $b (log: $b/build.log)"
  (cd "$b" && ./run.sh --aam-conf conf/upstream/aam.yaml --dv-conf conf/upstream/dv.yaml \
    --dvpred-conf conf/upstream/dvpred.yaml --seq-systems "D PHDV" "${opts[@]}" > build.log 2>&1) ||
    { tail -n 20 "$b/build.log" >&2; echo "$0: the build of seed $s failed ($b/build.log)" >&2; exit 1; }
  grep "Successfully finished" "$b/build.log" | tail -n 1
  touch "$b/.study_builds_done"
done
python3 -m vsynth.bin.builds_report --systems "$systems" --against "$against" "$root" "${builds[@]}"

#!/usr/bin/env bash
# A developer command, not part of CI: mutation testing of the core numerical modules with
# cosmic-ray. Each module is mutated in a scratch copy of src/ and tests/ (the working tree is never
# touched); every mutant is applied there in turn and the module's own tests are run against it. A
# mutant that no test kills is a behaviour change the tests let through.
#   tests/mutation/run.sh [--jobs N] [--out DIR] [module ...]
# modules: score mlpg segment frames sparse (default: all). Writes <out>/<module>.txt (surviving
# mutants as diffs) and prints a table of mutants, killed and surviving per module (default out:
# exp/mutation). Operators: cosmic-ray's core set without the bitwise, shift, power, modulo and
# floor-division replacements and identity comparisons, which mostly make code that crashes.
# Takes about an hour for all five modules with --jobs 2.
set -euo pipefail
cd "$(dirname "$0")/../.."

jobs=2
out=exp/mutation
. utils/parse_options.sh

declare -A source tests
source[score]=src/vsynth/scoring/score.py;       tests[score]='tests/test_dnn.py -k "score or protocol"'
source[mlpg]=src/vsynth/mlpg.py;         tests[mlpg]='tests/test_dnn.py -k "mlpg or gv"'
source[segment]=src/vsynth/dv/segment.py;    tests[segment]='tests/test_dv.py'
source[frames]=src/vsynth/features/frames.py
tests[frames]='tests/test_features.py tests/test_dnn.py::test_sparse_first_layer_equals_dense_one_hot_layer'
source[sparse]=src/vsynth/dnn/sparse.py;     tests[sparse]='tests/test_dnn.py -k "sparse or lazy"'
modules=("$@")
[ ${#modules[@]} -gt 0 ] || modules=(score mlpg segment frames sparse)
for m in "${modules[@]}"; do
  [ -n "${source[$m]:-}" ] || { echo "$0: unknown module '$m' (known: ${!source[*]})" >&2; exit 1; }
done

utils/setup_env.sh
python=$PWD/.venv/bin/python
"$python" -c "import cosmic_ray" 2>/dev/null \
  || "$python" -m pip install --quiet --disable-pip-version-check cosmic-ray==8.7.0 2> >(grep -v "^WARNING: Location" >&2)
mkdir -p "$out"
work=$(mktemp -d "${TMPDIR:-/tmp}/vsynth_mutation.XXXXXX")
trap 'rm -rf "$work"' EXIT

one() {
  local m=$1 dir=$work/$1
  mkdir -p "$dir"
  cp -r src tests conf pyproject.toml "$dir/"
  ln -s "$PWD/.venv" "$dir/.venv"
  cat > "$dir/cr.toml" <<EOT
[cosmic-ray]
module-path = "${source[$m]}"
timeout = 120.0
excluded-modules = []
test-command = "$python -m pytest -x -q -p no:cacheprovider ${tests[$m]//\"/\\\"}"

[cosmic-ray.distributor]
name = "local"

[cosmic-ray.filters.operators-filter]
exclude-operators = [
  "core/ReplaceBinaryOperator_\\\\w+_(FloorDiv|Mod|Pow|RShift|LShift|BitOr|BitAnd|BitXor)$",
  "core/ReplaceBinaryOperator_(FloorDiv|Mod|Pow|RShift|LShift|BitOr|BitAnd|BitXor)_\\\\w+",
  "core/ReplaceComparisonOperator_\\\\w+_(Is|IsNot)$",
]
EOT
  (
    cd "$dir"
    export PYTHONPATH=$dir/src  # the scratch copy's package, ahead of the editable install
    "$python" -m cosmic_ray.cli init cr.toml session.sqlite
    "$dir/.venv/bin/cr-filter-operators" session.sqlite cr.toml
    "$python" -m cosmic_ray.cli baseline cr.toml >/dev/null 2>&1 \
      || { echo "$0: $m: the tests fail on the unmutated code" >&2; exit 1; }
    "$python" -m cosmic_ray.cli exec cr.toml session.sqlite
    "$dir/.venv/bin/cr-report" --show-output session.sqlite > report.txt || true
    "$dir/.venv/bin/cr-report" --show-diff --surviving-only session.sqlite > survivors.txt || true
    "$python" - "$m" session.sqlite > summary.txt <<'EOP'
import sys
from cosmic_ray.work_db import use_db, WorkDB
from cosmic_ray.work_item import TestOutcome
name, db_path = sys.argv[1:]
with use_db(db_path, WorkDB.Mode.open) as db:
    results = [r for _, r in db.completed_work_items]
    total = len(results)
    survived = sum(r.test_outcome == TestOutcome.SURVIVED for r in results if r.test_outcome)
    skipped = sum(r.test_outcome is None for r in results)
print(f"{name} {total - skipped} {total - skipped - survived} {survived}")
EOP
  )
  cp "$dir/survivors.txt" "$out/$m.txt"
  cp "$dir/report.txt" "$out/$m.report.txt"
}

pids=()
for m in "${modules[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 2; done
  one "$m" > "$out/$m.log" 2>&1 &
  pids+=($!)
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=1; done
printf '| module | mutants run | killed | survived |\n|---|---|---|---|\n'
for m in "${modules[@]}"; do
  if [ -f "$work/$m/summary.txt" ]; then
    read -r name run killed survived < "$work/$m/summary.txt"
    echo "| $name (${source[$m]}) | $run | $killed | $survived |"
  else
    echo "| $m | failed: see $out/$m.log | | |"
  fi
done
exit $status

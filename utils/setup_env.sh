#!/usr/bin/env bash
# Create or refresh .venv with the pinned requirements and the vsynth package (editable).
# Idempotent: keyed on a hash of requirements.txt, pyproject.toml and the Python version, so a
# second call returns at once. Both ./run.sh and tests/run.sh call it.
#   utils/setup_env.sh [--python python3] [--force true|false]
set -euo pipefail

python=python3
force=false
help_message="Usage: $0 [--python python3] [--force false]"
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
. "$root/utils/parse_options.sh"

venv=$root/.venv
req=$root/requirements.txt
[ -f "$req" ] || { echo "$0: expected file $req to exist" >&2; exit 1; }
command -v "$python" >/dev/null || { echo "$0: $python not found; install Python >= 3.10" >&2; exit 1; }

key=$( { cat "$req" "$root/pyproject.toml"; "$python" -c 'import sys; print(sys.version)'; } | sha256sum | cut -d' ' -f1)
stamp=$venv/.setup.sha256

mkdir -p "$venv"
exec 9> "$venv/.setup.lock"
flock 9  # two concurrent callers (run.sh and tests) install once

if [ "$force" != true ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$key" ] && [ -x "$venv/bin/python" ]; then
  exit 0
fi

echo "$0: setting up $venv (this takes a few minutes the first time)" >&2
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" 2> >(grep -v "^WARNING: Location" >&2)
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e "$root" 2> >(grep -v "^WARNING: Location" >&2)
"$venv/bin/python" -c "import torch, cv2, av, kaldiio, kaldi_native_fbank, pocketsphinx, num2words, flask, waitress, selenium, fastapi, uvicorn, vsynth" \
  || { echo "$0: the environment in $venv does not import; see the errors above" >&2; exit 1; }
echo "$key" > "$stamp"
echo "$0: $venv is ready" >&2

#!/usr/bin/env bash
# The system tools beside the Python environment, where they are missing:
#   - eSpeak NG (Debian's espeak-ng: the voice of vsynth say --speak espeak, local/animate.sh --speak
#     espeak), by ./run.sh and tests/run.sh;
#   - with --exports true (tests/run.sh): the consumers the export tests read their files with,
#     Blender (Debian's blender, with python3-numpy for its glTF importer; large, a few minutes the
#     first time) and the Khronos glTF-Validator (npm's gltf-validator, pinned, into .tools/node).
# apt-get needs root; where a tool cannot be installed it says so and exits 0: what needs it then
# fails with a message naming the package (espeak-ng) or its tests skip, naming why.
#   utils/setup_tools.sh [--exports false]
set -euo pipefail

exports=false
gltf_validator=2.0.0-dev.3.10
help_message="Usage: $0 [--exports true|false]"
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
. "$root/utils/parse_options.sh"

packages=()
# grep reads the whole list (no -q): under pipefail, grep -q's early exit made ldconfig's write
# fail (SIGPIPE), so the installed library read as missing and every run called apt-get
command -v espeak-ng >/dev/null && ldconfig -p 2>/dev/null | grep libespeak-ng.so.1 >/dev/null || packages+=(espeak-ng)
if [ "$exports" = true ]; then
  command -v blender >/dev/null || packages+=(blender)
  [ -f /usr/lib/python3/dist-packages/numpy/__init__.py ] || packages+=(python3-numpy)
fi
if [ ${#packages[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
    echo "$0: ${packages[*]} missing and cannot be installed here (needs root and apt-get)" >&2
  else
    echo "$0: installing ${packages[*]} (Debian's packages)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null || echo "$0: apt-get update failed; trying the install anyway" >&2
    apt-get install -y -qq "${packages[@]}" >/dev/null \
      || echo "$0: apt-get could not install ${packages[*]}" >&2
  fi
fi
if [ "$exports" = true ]; then
  node_dir=$root/.tools/node
  if [ ! -f "$node_dir/node_modules/gltf-validator/package.json" ] \
      || ! grep -q "\"version\": \"$gltf_validator\"" "$node_dir/node_modules/gltf-validator/package.json"; then
    if command -v npm >/dev/null; then
      mkdir -p "$node_dir"
      npm install --silent --no-audit --no-fund --prefix "$node_dir" "gltf-validator@$gltf_validator" >/dev/null \
        || echo "$0: npm could not install gltf-validator@$gltf_validator; the glTF validation test will skip" >&2
    else
      echo "$0: no npm: the glTF validation test will skip" >&2
    fi
  fi
fi

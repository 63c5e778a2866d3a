#!/usr/bin/env bash
# Stage 15: the trained speaker as a self-contained model package (src/vsynth/package.py): the AAM and
# the speaker background, the no-video networks of the table of syntheses with their statistics and
# feature systems, the DV predictor, the duration and letter-to-sound models, the mouth shapes, and
# manifest.json (format and vsynth version, corpus, speaker, data licence, the systems with their test
# scores, every file's SHA-256). The package needs nothing of the recipe dir: copy it anywhere and
#   vsynth say "Hello there." -o hello.mp4 --model <package-dir>
# or load it in Python (vsynth.api.Synthesizer.load) or serve it (vsynth serve --model <package-dir>).
#   steps/export_model.sh [options] <recipe-dir> <package-dir>
# e.g. steps/export_model.sh . exp/package
set -euo pipefail

systems=     # systems of exp/systems.tsv to package, comma-separated (default: every no-video DNN system)
licence=     # the data's licence (default: the corpus recipe's; a generic corpus must give one)
tar=false    # true: also <package-dir>.tar

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <recipe-dir> <package-dir>"
  echo "e.g.: $0 . exp/package"
  echo "Options: --systems <a,b> --licence <text> --tar true|false"
  exit 1
fi
recipe=$1
dir=$2
extra=()
[ -n "$systems" ] && extra+=(--systems "$systems")
[ -n "$licence" ] && extra+=(--licence "$licence")
mapfile -t inputs < <(python3 -m vsynth.bin.export_model --list-inputs "${extra[@]}" "$recipe" "$dir")
[ ${#inputs[@]} -gt 0 ] || { echo "$0: ERROR: nothing to package in $recipe" >&2; exit 1; }
marker=$dir.done   # beside the package, so that the package holds only what its manifest lists
options="systems=$systems licence=$licence tar=$tar"
. utils/lock.sh "$(dirname "$dir")"   # the package dir itself is replaced whole by the export
if up_to_date --options "$options" "$marker" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$marker"
mkdir -p "$(dirname "$dir")/log"
[ "$tar" = true ] && extra+=(--tar)
python3 -m vsynth.bin.export_model "${extra[@]}" "$recipe" "$dir" 2>&1 | tee "$(dirname "$dir")/log/export_model.log"
outputs=()   # every file of the package: one changed since makes the stage redo it
while IFS= read -r f; do outputs+=(--output "$f"); done < <(find "$dir" -type f ! -name ".*" | sort)
[ "$tar" = true ] && outputs+=(--output "$dir.tar")
utils/mark_done.sh --options "$options" "${outputs[@]}" "$marker" "${inputs[@]}"

#!/usr/bin/env bash
# Make a recipe dir for another speaker or corpus, beside this one (like a Kaldi egs/<corpus>/s5):
#   utils/new_recipe.sh <dir>
# The scripts (run.sh, steps, utils, local, path.sh, cmd.sh), the package and its environment are
# links to this recipe's, so fixes reach every speaker; conf/ and db.sh are copies, the speaker's own
# settings. data/, exp/ and dump*/ are the new dir's own: two speakers' AAMs, backgrounds, feature
# statistics, DV inventories and networks never mix (stage 0 refuses a data/ of another speaker).
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "Usage: $0 <new-recipe-dir>" >&2
  echo "e.g.: $0 ../s2 && cd ../s2 && ./run.sh --speaker s2" >&2
  exit 1
fi
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dir=$1
if [ -e "$dir" ] && [ -n "$(ls -A "$dir")" ]; then
  echo "$0: $dir exists and is not empty; give a new directory" >&2
  exit 1
fi
"$root/utils/setup_env.sh"   # the environment the new dir links to
mkdir -p "$dir"
for name in run.sh path.sh cmd.sh utils steps local src pyproject.toml requirements.txt .venv; do
  ln -s "$root/$name" "$dir/$name"
done
cp -r "$root/conf" "$dir/conf"
# db.sh's relative defaults name places beside this recipe: the copy names them absolutely.
mirror=$(cd "$root" && unset GRID_MIRROR && . ./db.sh && realpath -m "$GRID_MIRROR")
sed "s#^export GRID_MIRROR=.*#export GRID_MIRROR=\"\${GRID_MIRROR:-$mirror}\"#" "$root/db.sh" > "$dir/db.sh"
echo "$0: made $dir (scripts linked to $root; conf/ and db.sh copied, yours to change)"

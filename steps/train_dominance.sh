#!/usr/bin/env bash
# Stage 8: fit the Cohen–Massaro dominance model (src/vsynth/dominance/): targets per phone, the
# dominance parameters per phone class sampled by emcee, from <data-dir>/phones.ctm (aligned phones)
# and <data-dir>/feats.scp (tracked AAM frames). Writes <exp>/{model.npz,fit.json,report.md,
# posterior.png,posterior.npz,dominance.yaml}; a killed fit resumes from <exp>/chain.npz.
set -euo pipefail

dominance_config=conf/dominance.yaml

cmdline="$0 $*"
echo "$cmdline"
. ./path.sh
. utils/stamps.sh
. utils/parse_options.sh

if [ $# -ne 2 ]; then
  echo "Usage: $0 [options] <data-dir> <exp-dir>"
  echo "e.g.: $0 data/train exp/dominance"
  echo "Options: --dominance-config <yaml>"
  exit 1
fi
data=$1
dir=$2
for f in "$data/phones.ctm" "$data/feats.scp" "$dominance_config"; do
  [ -f "$f" ] || { echo "$0: expected file $f to exist" >&2; exit 1; }
done
files=$(python3 -m vsynth.bin.show_config --validate dominance --files "$dominance_config")  # the config and its base chain
mapfile -t config_files <<< "$files"
inputs=("$data/phones.ctm" "$data/feats.scp" "${config_files[@]}")
. utils/lock.sh "$dir"
if up_to_date "$dir/.done" "${inputs[@]}"; then
  echo "$0: $dir is up to date; nothing to do"
  exit 0
fi
rm -f "$dir/.done"
mkdir -p "$dir/log"
echo "$cmdline" > "$dir/cmdline"
utils/atomic_write.sh "$dir/dominance.yaml" python3 -m vsynth.bin.show_config "$dominance_config"
python3 -m vsynth.bin.dominance train --config "$dominance_config" "$data" "$dir" 2>&1 | tee "$dir/log/train.log"
utils/mark_done.sh --output "$dir/model.npz" --output "$dir/fit.json" "$dir/.done" "${inputs[@]}"

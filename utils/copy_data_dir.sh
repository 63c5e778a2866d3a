#!/usr/bin/env bash
# Copies a data dir's files (each atomically, those present): its utterance lists, text, timings and
# media lists, and with --streams true its AAM stream too (feats.scp, which points at the same
# archive, frame_rate, feat_dim, utt2num_frames). Its DVs (dv.ctm) are never copied: the copy is
# for work that makes its own. A file the copy already holds as it is stays untouched (its time
# too), so that a rerun leaves the stages built on the copy up to date.
#   utils/copy_data_dir.sh [--streams false] <src-data-dir> <dest-data-dir>
set -euo pipefail

streams=false
. "$(dirname "$0")/parse_options.sh"

if [ $# -ne 2 ]; then
  echo "Usage: $0 [--streams false] <src-data-dir> <dest-data-dir>" >&2
  exit 1
fi
src=$1
dest=$2
[ -f "$src/utt2spk" ] || { echo "$0: expected file $src/utt2spk to exist" >&2; exit 1; }
files=(utt2spk spk2utt text phones.ctm words.ctm video.scp wav.scp)
[ "$streams" = true ] && files+=(feats.scp frame_rate feat_dim utt2num_frames)
mkdir -p "$dest"
for f in "${files[@]}"; do
  if [ -f "$src/$f" ] && ! cmp -s "$src/$f" "$dest/$f"; then
    "$(dirname "$0")/atomic_write.sh" "$dest/$f" < "$src/$f"
  fi
done

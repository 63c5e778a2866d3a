#!/usr/bin/env bash
# Fetch GRID speaker s1 (normal-quality video with audio, and word alignments) into <dir>, in the
# layout the data prep reads: <dir>/video/<id>.mpg and <dir>/align/<id>.align.
# A local mirror (--mirror, e.g. a shared copy of the corpus) is linked instead of downloaded.
# Fails with a clear message when neither a mirror nor the network is available.
set -euo pipefail

speaker=s1
mirror=                 # a directory already holding video/ and align/; linked, never copied
base_url=https://spandh.dcs.shef.ac.uk/gridcorpus  # the corpus' own distribution

echo "$0 $*"
. utils/parse_options.sh

if [ $# -ne 1 ]; then
  echo "Usage: $0 [--speaker s1] [--mirror <dir>] <dir>"
  echo "e.g.: $0 downloads/grid"
  exit 1
fi
dir=$1

if [ -d "$dir/video" ] && [ -d "$dir/align" ]; then
  echo "$0: $dir already holds the corpus; nothing to do"
  exit 0
fi
if [ -n "$mirror" ] && [ -d "$mirror/video" ] && [ -d "$mirror/align" ]; then
  mkdir -p "$(dirname "$dir")"
  ln -sfn "$(cd "$mirror" && pwd)" "$dir"
  echo "$0: linked $dir -> $mirror"
  exit 0
fi

command -v curl >/dev/null || { echo "$0: curl is needed to download GRID" >&2; exit 1; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/grid.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
# Normal-quality MPEG-1 video (with audio) and the word alignments.
for f in "video/$speaker.mpg_vcd.zip" "align/$speaker.tar"; do
  if ! curl -fL --retry 2 --connect-timeout 20 -o "$tmp/${f##*/}" "$base_url/$speaker/$f"; then
    echo "$0: could not download $base_url/$speaker/$f: no network access to the GRID distribution." >&2
    echo "$0: fetch GRID $speaker by hand (https://spandh.dcs.shef.ac.uk/gridcorpus/) and set GRID=<dir> in db.sh or the environment." >&2
    exit 1
  fi
done
python3 - "$tmp" "$speaker" <<'PY'
import pathlib, shutil, sys, tarfile, zipfile
tmp, speaker = pathlib.Path(sys.argv[1]), sys.argv[2]
zipfile.ZipFile(tmp / f"{speaker}.mpg_vcd.zip").extractall(tmp / "v")
with tarfile.open(tmp / f"{speaker}.tar") as t:
    t.extractall(tmp / "a", filter="data")
for sub, pattern, sources in (("video", "*.mpg", tmp / "v"), ("align", "*.align", tmp / "a")):
    (tmp / "x" / sub).mkdir(parents=True, exist_ok=True)
    for f in sources.rglob(pattern):
        shutil.move(str(f), tmp / "x" / sub / f.name)
PY
[ -n "$(ls "$tmp/x/video")" ] && [ -n "$(ls "$tmp/x/align")" ] \
  || { echo "$0: the downloaded archives did not hold $speaker's videos and alignments" >&2; exit 1; }
mkdir -p "$(dirname "$dir")"
rm -rf "$dir.partial"
mv "$tmp/x" "$dir.partial"
mv "$dir.partial" "$dir"
echo "$0: GRID $speaker is in $dir"

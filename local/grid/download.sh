#!/usr/bin/env bash
# Fetch one GRID speaker (normal-quality video with audio, and word alignments) into the GRID root
# <dir>, in the layout the data prep reads: <dir>/<speaker>/video/<id>.mpg and .../align/<id>.align.
# Nothing is done when <dir> already holds that speaker (local/grid/speaker_root.sh: for s1 the flat
# <dir>/{video,align} counts too). A local mirror (--mirror: a GRID root, or a flat copy of s1
# such as ../shared/corpora/grid_s1) that holds the speaker is linked instead of downloaded.
# Fails with a clear message when neither the mirror nor the network has the speaker, and at once,
# without trying the network, where GRID_DOWNLOAD=false (db.sh: a machine that is offline).
set -euo pipefail

speaker=s1
mirror=                 # a directory already holding video/ and align/; linked, never copied
base_url=https://spandh.dcs.shef.ac.uk/gridcorpus  # the corpus' own distribution

echo "$0 $*"
. utils/parse_options.sh

if [ $# -ne 1 ]; then
  echo "Usage: $0 [--speaker s1] [--mirror <grid-root>] <dir>"
  echo "e.g.: $0 downloads/grid"
  exit 1
fi
dir=$1

if have=$(local/grid/speaker_root.sh "$dir" "$speaker" 2> /dev/null); then
  echo "$0: $have already holds GRID speaker $speaker; nothing to do"
  exit 0
fi
[[ "$speaker" =~ ^s[0-9]+$ ]] || { echo "$0: '$speaker' is not a GRID speaker id (s1, s2, ..., s34)" >&2; exit 1; }
if [ -n "$mirror" ] && source=$(local/grid/speaker_root.sh "$mirror" "$speaker" 2> /dev/null); then
  mkdir -p "$dir"
  ln -sfn "$(cd "$source" && pwd)" "$dir/$speaker"
  echo "$0: linked $dir/$speaker -> $source"
  exit 0
fi

why=$(local/grid/speaker_root.sh "$dir" "$speaker" 2>&1 || true)
if [ "${GRID_DOWNLOAD:-true}" = false ]; then
  echo "$0: ${why#*: }${mirror:+ (nor in the mirror $mirror)}; not downloading it (GRID_DOWNLOAD=false, db.sh)" >&2
  exit 1
fi
echo "$0: ${why#*: }${mirror:+ (nor in the mirror $mirror)}; downloading it from $base_url" >&2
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
mkdir -p "$dir"
rm -rf "$dir/$speaker.partial"
mv "$tmp/x" "$dir/$speaker.partial"
mv "$dir/$speaker.partial" "$dir/$speaker"
echo "$0: GRID $speaker is in $dir/$speaker"

#!/usr/bin/env bash
# Writes a file atomically:
#   utils/atomic_write.sh <dest> <command> [args...]    the command's standard output
#   utils/atomic_write.sh <dest> < <file>                a copy of standard input (cp, atomically)
# The output goes to a temporary file beside <dest> (a unique name) and replaces <dest> only when
# the command (or the copy) succeeded and the data reached the disk; on any failure (a full disk,
# a failing command) <dest> is left as it was and the exit status is non-zero.
[ $# -ge 1 ] || { echo "Usage: $0 <dest> [<command> args...]" >&2; exit 2; }
dest=$1
shift
dir=$(dirname "$dest")
tmp=$(mktemp "$dir/.$(basename "$dest").XXXXXX.tmp") || { echo "$0: cannot create a file in $dir" >&2; exit 1; }
trap 'rm -f "$tmp"' EXIT
if [ $# -gt 0 ]; then
  "$@" > "$tmp" || { rc=$?; echo "$0: not writing $dest: '$*' failed (exit $rc)" >&2; exit 1; }
else
  cat > "$tmp" || { echo "$0: not writing $dest: the copy failed (disk full?)" >&2; exit 1; }
fi
sync "$tmp" 2>/dev/null || { echo "$0: not writing $dest: cannot flush it to disk" >&2; exit 1; }
chmod "$(printf '%o' $((0666 & ~$(umask))))" "$tmp"
mv -f "$tmp" "$dest" || { echo "$0: cannot move the new $dest into place" >&2; exit 1; }
trap - EXIT

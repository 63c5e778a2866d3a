# shellcheck shell=bash
# Sourced by a step to own its output dirs for as long as it runs:
#   . utils/lock.sh <dir>...
# Takes an exclusive flock on <dir>/.lock for each dir (creating the dir). A second run on the same
# dir refuses at once, naming the dir and the run that holds it; dirs an enclosing step already holds
# (VSYNTH_LOCKS, inherited) are not locked twice. The locks go when the step's process ends.
for _lock_dir in "$@"; do
  mkdir -p "$_lock_dir" || { echo "$0: cannot create $_lock_dir" >&2; exit 1; }
  _lock_real=$(cd "$_lock_dir" && pwd -P)
  case ":${VSYNTH_LOCKS:-}:" in *":$_lock_real:"*) continue ;; esac
  exec {_lock_fd}>>"$_lock_real/.lock" || { echo "$0: cannot open $_lock_dir/.lock (read-only dir?)" >&2; exit 1; }
  if ! flock -n "$_lock_fd"; then
    echo "$0: $_lock_dir is in use by another run ($(cat "$_lock_real/.lock" 2>/dev/null || echo unknown));" \
      "wait for it to finish, or write elsewhere" >&2
    exit 1
  fi
  { echo "pid $$: $0" > "$_lock_real/.lock"; } 2>/dev/null || true  # who holds it (best effort: a full disk)
  export VSYNTH_LOCKS="${VSYNTH_LOCKS:-}:$_lock_real"
done
unset _lock_dir _lock_real

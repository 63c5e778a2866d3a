#!/usr/bin/env bash
# Local job runner with Kaldi's run.pl contract:
#   utils/run_local.sh [--max-jobs-run N] [JOB=1:N] <log-file> <command> [args...]
# Every occurrence of the variable name (JOB) in the log file and the command is replaced by the job
# index. Arguments are joined into one bash command line; an argument with whitespace or shell
# specials is quoted, so pass a pipe as '\|' to make it a pipe; a command given as one argument is
# run as it is, as a shell command line. Each log starts with the command line
# and start time and ends with the exit code and elapsed time. Exits 1 if any job failed, after
# printing the tail of each failing log.
set -u

max_jobs_run=
tail_lines=20

usage() {
  echo "Usage: $0 [--max-jobs-run N] [JOB=1:N] <log-file> <command> [args...]" >&2
  echo "e.g.: $0 --max-jobs-run 2 JOB=1:4 exp/x/log/align.JOB.log python -m vsynth.bin.align_phones ... JOB" >&2
  exit 1
}

while [ $# -gt 0 ]; do
  case "$1" in
    --max-jobs-run) [ $# -ge 2 ] || usage; max_jobs_run=$2; shift 2 ;;
    --tail-lines) [ $# -ge 2 ] || usage; tail_lines=$2; shift 2 ;;
    # Options other backends take (memory, threads, gpu) are accepted and ignored locally.
    --mem|--num-threads|--gpu|--time) [ $# -ge 2 ] || usage; shift 2 ;;
    --) shift; break ;;
    --*) echo "$0: unknown option $1" >&2; usage ;;
    *) break ;;
  esac
done

jobname=
start=1
end=1
if [[ "${1:-}" =~ ^([A-Za-z_][A-Za-z0-9_]*)=([0-9]+):([0-9]+)$ ]]; then
  jobname=${BASH_REMATCH[1]}
  start=${BASH_REMATCH[2]}
  end=${BASH_REMATCH[3]}
  shift
  if [ "$start" -gt "$end" ] || [ "$start" -lt 1 ]; then
    echo "$0: bad job range $jobname=$start:$end" >&2; exit 1
  fi
elif [[ "${1:-}" =~ ^([A-Za-z_][A-Za-z0-9_]*)=([0-9]+)$ ]]; then
  jobname=${BASH_REMATCH[1]}
  start=${BASH_REMATCH[2]}
  end=$start
  shift
fi
[ $# -ge 2 ] || usage
logfile_pattern=$1
shift

if [ -n "$max_jobs_run" ] && ! [[ "$max_jobs_run" =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: --max-jobs-run must be a positive integer, got '$max_jobs_run'" >&2; exit 1
fi
[ -n "$max_jobs_run" ] || max_jobs_run=$((end - start + 1))

# Build the command line once, Kaldi-style: plain words as they are, others quoted.
# A single argument is taken as a whole shell command line.
cmdline=
[ $# -eq 1 ] && cmdline=$1
[ $# -eq 1 ] && shift
for arg in "$@"; do
  if [[ "$arg" =~ ^[^[:space:]\"\'\`\$\\\;\&\|\<\>\(\)\*\?\[\]\#\~\!]+$ ]] || [ "$arg" = "|" ]; then
    cmdline+="$arg "
  else
    printf -v q '%q' "$arg"
    cmdline+="$q "
  fi
done

cmdline=${cmdline% }

run_one() {
  local job=$1 log cmd t0 rc
  log=$logfile_pattern
  cmd=$cmdline
  if [ -n "$jobname" ]; then
    log=${log//$jobname/$job}
    cmd=${cmd//$jobname/$job}
  fi
  mkdir -p "$(dirname "$log")" || return 1
  t0=$(date +%s)
  {
    echo "# $cmd"
    echo "# Started at $(date)"
    echo "#"
  } > "$log"
  # Tools keep the traceback of an expected failure in the log, as '# ' lines (vsynth.utils.cli).
  VSYNTH_ERROR_LOG=$log bash -o pipefail -c "$cmd" >> "$log" 2>&1 < /dev/null
  rc=$?
  {
    echo "# Accounting: time=$(( $(date +%s) - t0 )) threads=1"
    echo "# Ended (code $rc) at $(date), elapsed time $(( $(date +%s) - t0 )) seconds"
  } >> "$log"
  return $rc
}

for ((job = start; job <= end; job++)); do
  while [ "$(jobs -rp | wc -l)" -ge "$max_jobs_run" ]; do
    wait -n 2>/dev/null || true
  done
  run_one "$job" &
done
wait

failed=0
for ((job = start; job <= end; job++)); do
  log=$logfile_pattern
  [ -n "$jobname" ] && log=${log//$jobname/$job}
  if ! tail -n 1 "$log" 2>/dev/null | grep -q '^# Ended (code 0)'; then
    failed=$((failed + 1))
    echo "$0: job $job failed, log is in $log; its last $tail_lines lines (tracebacks aside):" >&2
    grep -v '^# ' "$log" 2>/dev/null | tail -n "$tail_lines" | sed 's/^/    /' >&2
  fi
done
if [ "$failed" -gt 0 ]; then
  total=$((end - start + 1))
  echo "$0: $failed / $total failed" >&2
  exit 1
fi
exit 0

# shellcheck shell=bash
# Sourced by the job backends (utils/run_local.sh, utils/slurm.sh) after their options: reads
# [JOB=1:N] <log-file> <command> [args...] from the caller's arguments into jobname, start, end,
# logfile_pattern and cmdline (the command as one bash command line, Kaldi-style: plain words as
# they are, others quoted; a single argument is taken as a whole shell command line), checks
# --max-jobs-run, and defines job_log <job> and check_job_logs (the failed jobs, named with the tails
# of their logs).
: "${tail_lines:=20}"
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

cmdline=
if [ $# -eq 1 ]; then
  cmdline=$1
  shift
fi
for arg in "$@"; do
  if [[ "$arg" =~ ^[^[:space:]\"\'\`\$\\\;\&\|\<\>\(\)\*\?\[\]\#\~\!]+$ ]] || [ "$arg" = "|" ]; then
    cmdline+="$arg "
  else
    printf -v q '%q' "$arg"
    cmdline+="$q "
  fi
done
cmdline=${cmdline% }

if [ -n "$max_jobs_run" ] && ! [[ "$max_jobs_run" =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: --max-jobs-run must be a positive integer, got '$max_jobs_run'" >&2; exit 1
fi
[ -n "$max_jobs_run" ] || max_jobs_run=$((end - start + 1))

job_log() {  # the log file of job $1
  local log=$logfile_pattern
  [ -n "$jobname" ] && log=${log//$jobname/$1}
  echo "$log"
}

check_job_logs() {  # exit 1, naming each failed job and the tail of its log, if any job failed
  local job log failed=0 total=$((end - start + 1))
  for ((job = start; job <= end; job++)); do
    log=$(job_log "$job")
    if ! tail -n 1 "$log" 2>/dev/null | grep -q '^# Ended (code 0)'; then
      failed=$((failed + 1))
      if [ -f "$log" ]; then
        echo "$0: job $job failed, log is in $log; its last $tail_lines lines (tracebacks aside):" >&2
        grep -v '^#\( \|$\)' "$log" 2>/dev/null | tail -n "$tail_lines" | sed 's/^/    /' >&2
      else
        echo "$0: job $job failed: it never wrote its log $log" >&2
      fi
    fi
  done
  if [ "$failed" -gt 0 ]; then
    echo "$0: $failed / $total failed${1:+ ($1)}" >&2
    exit 1
  fi
}

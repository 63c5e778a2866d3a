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

# shellcheck source=utils/job_args.sh
. "$(dirname "$0")/job_args.sh"

run_one() {
  local job=$1 cmd=$cmdline
  [ -n "$jobname" ] && cmd=${cmd//$jobname/$job}
  "$(dirname "$0")/run_job.sh" "$(job_log "$job")" "$cmd"
}

for ((job = start; job <= end; job++)); do
  while [ "$(jobs -rp | wc -l)" -ge "$max_jobs_run" ]; do
    wait -n 2>/dev/null || true
  done
  run_one "$job" &
done
wait
check_job_logs ""
exit 0

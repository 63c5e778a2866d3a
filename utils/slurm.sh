#!/usr/bin/env bash
# Slurm job backend with the contract of utils/run_local.sh (Kaldi's slurm.pl):
#   utils/slurm.sh [--max-jobs-run N] [--num-threads N] [--mem 4G] [--gpu N] [--time 1:00:00]
#                  [--config conf/slurm.conf] [JOB=1:N] <log-file> <command> [args...]
# submits one sbatch array (tasks 1..N, at most --max-jobs-run at once) and waits for it. Each task
# runs the command with JOB replaced by its index, in this directory and environment, and writes its
# log where run_local.sh puts it (the same header and "# Ended (code N)" line). A failed task makes
# the call fail, naming the task ids and their logs; Ctrl-C (or SIGTERM) cancels the array.
# Queue settings (partition, account, qos, extra sbatch options) come from --config
# (conf/slurm.conf). Slurm's own output for each task (errors before the command starts) goes to
# <log-dir>/q/. Switch a recipe to it in cmd.sh.
set -u

max_jobs_run=
tail_lines=20
num_threads=1
mem=
gpu=0
time_limit=
config=conf/slurm.conf

usage() {
  echo "Usage: $0 [--max-jobs-run N] [--num-threads N] [--mem M] [--gpu N] [--time T] [--config F] [JOB=1:N] <log-file> <command> [args...]" >&2
  echo "e.g.: $0 --max-jobs-run 4 JOB=1:8 exp/x/log/align.JOB.log python -m vsynth.bin.align_phones ... JOB" >&2
  exit 1
}

while [ $# -gt 0 ]; do
  case "$1" in
    --max-jobs-run) [ $# -ge 2 ] || usage; max_jobs_run=$2; shift 2 ;;
    --tail-lines) [ $# -ge 2 ] || usage; tail_lines=$2; shift 2 ;;
    --num-threads) [ $# -ge 2 ] || usage; num_threads=$2; shift 2 ;;
    --mem) [ $# -ge 2 ] || usage; mem=$2; shift 2 ;;
    --gpu) [ $# -ge 2 ] || usage; gpu=$2; shift 2 ;;
    --time) [ $# -ge 2 ] || usage; time_limit=$2; shift 2 ;;
    --config) [ $# -ge 2 ] || usage; config=$2; shift 2 ;;
    --) shift; break ;;
    --*) echo "$0: unknown option $1" >&2; usage ;;
    *) break ;;
  esac
done

# shellcheck source=utils/job_args.sh
. "$(dirname "$0")/job_args.sh"

command -v sbatch > /dev/null || { echo "$0: sbatch not found: is Slurm installed (utils/setup_slurm.sh)?" >&2; exit 1; }
[[ "$num_threads" =~ ^[1-9][0-9]*$ ]] || { echo "$0: --num-threads must be a positive integer, got '$num_threads'" >&2; exit 1; }
[[ "$gpu" =~ ^[0-9]+$ ]] || { echo "$0: --gpu must be a count, got '$gpu'" >&2; exit 1; }

# Queue settings: "<key>=<value>" lines of partition, account, qos, extra (more sbatch options).
partition='' account='' qos='' extra=''
if [ -f "$config" ]; then
  while IFS= read -r line || [ -n "$line" ]; do
    line=${line%%#*}
    [[ "$line" =~ ^[[:space:]]*$ ]] && continue
    if [[ "$line" =~ ^[[:space:]]*(partition|account|qos|extra)[[:space:]]*=[[:space:]]*(.*[^[:space:]])?[[:space:]]*$ ]]; then
      printf -v "${BASH_REMATCH[1]}" '%s' "${BASH_REMATCH[2]}"
    else
      echo "$0: $config: cannot read the line '$line' (expected partition=, account=, qos= or extra=)" >&2
      exit 1
    fi
  done < "$config"
fi

logdir=$(dirname "$(job_log "$start")")
qdir=$logdir/q
mkdir -p "$qdir" || { echo "$0: cannot create $qdir" >&2; exit 1; }
name=$(basename "$logfile_pattern")
name=${name%.log}
name=${name//$jobname/}
name=${name%.}
name=${name:-job}
script=$qdir/$name.sh
here=$(pwd -P)
# shellcheck disable=SC2016  # the task script's own variables, expanded when it runs
if ! {
  echo "#!/usr/bin/env bash"
  echo "# Written by utils/slurm.sh: one task of the array runs job \$SLURM_ARRAY_TASK_ID."
  printf 'cd %q || exit 1\n' "$here"
  printf 'jobname=%q\n' "$jobname"
  printf 'pattern=%q\n' "$logfile_pattern"
  printf 'cmdline=%q\n' "$cmdline"
  echo 'job=$SLURM_ARRAY_TASK_ID'
  echo 'log=$pattern cmd=$cmdline'
  echo 'if [ -n "$jobname" ]; then log=${log//$jobname/$job}; cmd=${cmd//$jobname/$job}; fi'
  printf 'exec %q "$log" "$cmd"\n' "$here/utils/run_job.sh"
} > "$script.tmp" || ! mv "$script.tmp" "$script"; then
  echo "$0: cannot write $script" >&2
  exit 1
fi

for ((job = start; job <= end; job++)); do rm -f "$(job_log "$job")"; done  # no stale log reads as done
opts=(--parsable --export=ALL --job-name="vsynth-$name" --chdir="$here"
      --array="$start-$end%$max_jobs_run" --output="$qdir/$name.%a.out" --cpus-per-task="$num_threads")
[ -n "$mem" ] && opts+=(--mem="$mem")
[ "$gpu" -gt 0 ] && opts+=(--gres="gpu:$gpu")
[ -n "$time_limit" ] && opts+=(--time="$time_limit")
[ -n "$partition" ] && opts+=(--partition="$partition")
[ -n "$account" ] && opts+=(--account="$account")
[ -n "$qos" ] && opts+=(--qos="$qos")
read -r -a extra_opts <<< "$extra"
opts+=("${extra_opts[@]}")

# Submit, then poll the queue until the array has left it (sbatch --wait polls every 10 s at the
# end; this notices the end within half a second). The tasks' logs say how each ended.
# The trap is set before the submission: a task can start (and a user see its log) before sbatch
# has answered, and an interrupt then must still cancel the array. Bash runs the trap once the
# foreground sbatch has returned, and its answer is in a file by then.
jobid=
# shellcheck disable=SC2329  # called by the trap
cancel() {
  trap - INT TERM
  [ -n "$jobid" ] || jobid=$(cut -d';' -f1 "$qdir/$name.sbatch.out" 2>/dev/null)
  if [ -z "$jobid" ]; then
    echo "$0: interrupted before Slurm answered: no array was submitted ($name)" >&2
    exit 130
  fi
  scancel "$jobid" 2>/dev/null
  echo "$0: interrupted: cancelled Slurm array $jobid ($name, tasks $start-$end)" >&2
  exit 130
}
trap cancel INT TERM
rm -f "$qdir/$name.sbatch.out"
sbatch "${opts[@]}" "$script" > "$qdir/$name.sbatch.out" 2> "$qdir/$name.sbatch.err" || true
jobid=$(cut -d';' -f1 "$qdir/$name.sbatch.out")
if [ -z "$jobid" ]; then
  echo "$0: sbatch did not submit the array:" >&2
  sed 's/^/    /' "$qdir/$name.sbatch.err" >&2
  exit 1
fi
errors=0
while :; do
  if out=$(squeue -h -j "$jobid" -o %i 2>&1); then
    [ -z "$out" ] && break
    errors=0
  else
    case "$out" in *"Invalid job id"*) break ;; esac  # finished and already purged
    errors=$((errors + 1))
    if [ "$errors" -gt 120 ]; then
      echo "$0: cannot ask Slurm about array $jobid for a minute: $out" >&2
      exit 1
    fi
  fi
  sleep 0.5 & wait $!  # a trap runs as soon as a signal comes
done
trap - INT TERM
check_job_logs "Slurm array $jobid; Slurm's own output of each task: $qdir/$name.<task>.out"
exit 0

#!/usr/bin/env bash
# Runs one job of a backend's array: utils/run_job.sh <log-file> <command-line>. The log starts with
# the command line and start time and ends with the exit code and elapsed time (the backends read
# that last line); the exit code is the command's. Tools keep the traceback of an expected failure
# in the log, as '# ' lines (vsynth.utils.cli reads VSYNTH_ERROR_LOG).
log=$1
cmd=$2
mkdir -p "$(dirname "$log")" || exit 1
t0=$(date +%s)
{
  echo "# $cmd"
  echo "# Started at $(date)${SLURM_JOB_ID:+ (Slurm job $SLURM_JOB_ID${SLURM_ARRAY_TASK_ID:+, task $SLURM_ARRAY_TASK_ID} on $(hostname -s))}"
  echo "#"
} > "$log"
VSYNTH_ERROR_LOG=$log bash -o pipefail -c "$cmd" >> "$log" 2>&1 < /dev/null
rc=$?
{
  echo "# Accounting: time=$(( $(date +%s) - t0 )) threads=${SLURM_CPUS_PER_TASK:-1}"
  echo "# Ended (code $rc) at $(date), elapsed time $(( $(date +%s) - t0 )) seconds"
} >> "$log"
exit $rc

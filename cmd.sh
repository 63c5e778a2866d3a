# shellcheck shell=bash
# Job backends. "utils/run_local.sh" runs the jobs of a JOB=1:N array on this machine,
# at most --max-jobs-run at a time. A cluster backend would take the same arguments.
export train_cmd="utils/run_local.sh"
export decode_cmd="utils/run_local.sh"
export cpu_cmd="utils/run_local.sh"

# shellcheck shell=bash
# Job backends. "utils/run_local.sh" runs the jobs of a JOB=1:N array on this machine,
# at most --max-jobs-run at a time. "utils/slurm.sh" (same arguments) submits them as one Slurm
# array (queue settings in conf/slurm.conf): to run on a cluster, set these three to utils/slurm.sh.
export train_cmd="utils/run_local.sh"
export decode_cmd="utils/run_local.sh"
export cpu_cmd="utils/run_local.sh"

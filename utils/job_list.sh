# shellcheck shell=bash
# Sourced by scripts that run a list of commands through a job backend (utils/run_local.sh,
# utils/slurm.sh), one command a line of the list, job k running line k:
#   job_line <command> [args...] >> <list>   # one line, each word quoted for the shell (a path may hold a space)
#   $cmd JOB=1:N <log> "$(job_list_cmd <list>)"   # the backend's command line for job JOB
job_line() { printf '%q ' "$@"; echo; }
# shellcheck disable=SC2016 # the $(...) is the job's, expanded when the backend runs it
job_list_cmd() { printf 'eval "$(sed -n JOBp %q)"' "$1"; }

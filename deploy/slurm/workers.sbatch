#!/usr/bin/env bash
# kestrel workers as a Slurm job array: one worker per array task.
#
#   KESTREL_COORDINATOR=http://HOST:7878 KESTREL_TOKEN_FILE=/path/token \
#     sbatch --array=1-16 --cpus-per-task=8 deploy/slurm/workers.sbatch
#
# Environment (exported to the job by sbatch's default --export=ALL):
#   KESTREL_COORDINATOR  the coordinator's URL (required)
#   KESTREL_TOKEN or KESTREL_TOKEN_FILE  the farm's token (one of them required)
#   KESTREL_WORKER       the kestrel-worker binary (default: kestrel-worker on PATH)
#   KESTREL_CACHE_ROOT   node-local folder for the scene cache (default: $TMPDIR or /tmp)
#   KESTREL_TLS_CA       the CA file for an https:// coordinator (optional)
# Threads: --cpus-per-task (SLURM_CPUS_PER_TASK, which the worker reads itself).
# Preemption and scancel send SIGTERM first: the worker returns the samples it
# finished and exits (see the README's "Deploying it safely"); give it time with
# sbatch's --signal or the cluster's KillWait (30 s by default).
#SBATCH --job-name=kestrel-workers
#SBATCH --ntasks=1
#SBATCH --output=kestrel-worker-%A_%a.log
set -euo pipefail

: "${KESTREL_COORDINATOR:?set KESTREL_COORDINATOR to the coordinator URL}"
worker=${KESTREL_WORKER:-kestrel-worker}
name="slurm-${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-0}}-${SLURM_ARRAY_TASK_ID:-0}"
cache="${KESTREL_CACHE_ROOT:-${TMPDIR:-/tmp}}/kestrel-cache-${name}"
args=(--coordinator "$KESTREL_COORDINATOR" --name "$name" --cache-dir "$cache")
if [[ -n "${KESTREL_TOKEN_FILE:-}" ]]; then
    args+=(--token-file "$KESTREL_TOKEN_FILE")
elif [[ -z "${KESTREL_TOKEN:-}" ]]; then
    echo "set KESTREL_TOKEN or KESTREL_TOKEN_FILE" >&2
    exit 2
fi
if [[ -n "${KESTREL_TLS_CA:-}" ]]; then
    args+=(--tls-ca "$KESTREL_TLS_CA")
fi
# exec: the worker itself receives Slurm's SIGTERM and drains.
exec "$worker" "${args[@]}"

#!/bin/bash
# A Sextant campaign as a Slurm job array: array task I runs shard I of N (N, the shard count, is
# the third argument), on a whole node (--exclusive: every core as a thread, whatever the node's
# size), then merges the campaign if every shard's part is there, so the last task to finish
# writes OUT_DIR/campaign.parquet and report.md: no dependent merge job to wait on.
#
#   sbatch --array=0-99 campaigns/slurm.sbatch CONFIG.toml /shared/OUT_DIR 100
#
# Retry failed tasks with the same arguments and only their ids (a task whose part is complete
# skips it; the last of the retried tasks to finish merges):
#
#   sbatch --array=3,17 campaigns/slurm.sbatch CONFIG.toml /shared/OUT_DIR 100
#
# or requeue them in place (`scontrol requeue JOBID_3`). OUT_DIR must be on a file system every
# node sees. SEXTANT names the binary (default: sextant on PATH).
#SBATCH --job-name=sextant-campaign
#SBATCH --array=0-99
#SBATCH --exclusive
#SBATCH --time=02:00:00
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
usage="usage: sbatch --array=0-N-1 campaigns/slurm.sbatch CONFIG.toml OUT_DIR N"
config="${1:?$usage}"
out="${2:?$usage}"
shards="${3:?$usage}"
sextant="${SEXTANT:-sextant}"
"$sextant" campaign "$config" --out "$out" --shards "$shards"
# One merge at a time (two tasks may finish together); each merge writes the same bytes.
exec flock "$out/.merge.lock" "$sextant" campaign merge "$out" --if-complete

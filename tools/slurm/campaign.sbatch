#!/usr/bin/env bash
# One shard of a campaign per task of a Slurm job array. Submitted by submit.sh:
#
#   sbatch --array=0-$((N - 1)) tools/slurm/campaign.sbatch OUT SCENARIO [campaign args...]
#
# Task i writes OUT/shard-i; `--shard auto` reads SLURM_ARRAY_TASK_ID and
# SLURM_ARRAY_TASK_COUNT, so the number of shards is the array's size. `--resume` makes a
# requeued (preempted) task skip the runs it already finished. `exec` makes the campaign
# the job's process, so scancel's SIGTERM reaches it: it writes what finished and exits 143.
# The binary is $FEASIBLE (sbatch passes the submitting environment on), else `feasible`
# on PATH.
#SBATCH --job-name=feasible-campaign
#SBATCH --cpus-per-task=1
#SBATCH --requeue
set -euo pipefail
out=$1
shift
exec "${FEASIBLE:-feasible}" campaign "$@" --shard auto --resume \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" -o "$out/shard-$SLURM_ARRAY_TASK_ID"

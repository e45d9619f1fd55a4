#!/usr/bin/env bash
# Merges the N shards of a campaign job array into OUT/merged. Submitted by submit.sh with
# `--dependency=afterok:<array job>`, so it starts only when every task succeeded:
#
#   sbatch --dependency=afterok:JOB tools/slurm/merge.sbatch OUT N [merge args...]
#
# Every shard folder is named, so a missing one is reported by name.
#SBATCH --job-name=feasible-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
out=$1
n=$2
shift 2
dirs=()
for ((i = 0; i < n; i++)); do
    dirs+=("$out/shard-$i")
done
exec "${FEASIBLE:-feasible}" campaign merge "${dirs[@]}" -o "$out/merged" "$@"

#!/usr/bin/env bash
# Submits a campaign to Slurm as a job array of N shards and a merge job that runs when all
# of them succeeded:
#
#   tools/slurm/submit.sh -n N -o OUT [-p PARTITION] [--require-pass-rate R] \
#       -- SCENARIO [--sweep ...] [--seeds ...] [--set ...]
#
# OUT must be on a file system every node sees. Shard i writes OUT/shard-i, the merge
# OUT/merged; Slurm's logs go to OUT/logs. Prints the two job ids on the last line
# ("ARRAY_JOB MERGE_JOB"). The binary is $FEASIBLE, else `feasible` on PATH.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n="" out="" merge_args=() part=()
while [[ $# -gt 0 ]]; do
    case "$1" in
    -n) n=$2; shift 2 ;;
    -o) out=$2; shift 2 ;;
    -p) part=(--partition "$2"); shift 2 ;;
    --require-pass-rate) merge_args+=(--require-pass-rate "$2"); shift 2 ;;
    --) shift; break ;;
    *) echo "submit.sh: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
    esac
done
if [[ -z $n || -z $out || $# -lt 1 ]] || ! [[ $n =~ ^[1-9][0-9]*$ ]]; then
    echo "submit.sh: usage: $0 -n N -o OUT [-p PARTITION] [--require-pass-rate R] -- SCENARIO [campaign args...]" >&2
    exit 2
fi
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
array=$(sbatch --parsable "${part[@]}" --array="0-$((n - 1))" \
    --output="$out/logs/shard-%a.out" \
    "$here/campaign.sbatch" "$out" "$@")
array=${array%%;*}
merge=$(sbatch --parsable "${part[@]}" --dependency="afterok:$array" --kill-on-invalid-dep=yes \
    --output="$out/logs/merge.out" \
    "$here/merge.sbatch" "$out" "$n" "${merge_args[@]}")
merge=${merge%%;*}
echo "submit.sh: array job $array ($n shards), merge job $merge; results in $out/merged" >&2
echo "$array $merge"

#!/usr/bin/env bash
# The merge job of a sharded Fluxpin campaign: runs after every array task succeeded
# (submit.sh gives it --dependency=afterok:<array job id>).
#
#   sbatch --dependency=afterok:$ARRAY deploy/slurm/merge.sbatch OUT_DIR N
#
# Merges OUT_DIR/shard-0 .. shard-(N-1) into OUT_DIR/merged: the runs.csv and
# summary.json a single-machine `sil campaign` writes.
#SBATCH --job-name=fluxpin-campaign-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=fluxpin-campaign-merge-%j.out
set -euo pipefail
out=${1:?usage: merge.sbatch OUT_DIR N}
n=${2:?usage: merge.sbatch OUT_DIR N}
shards=()
for k in $(seq 0 $(( n - 1 ))); do shards+=("$out/shard-$k"); done
exec "${FLUXPIN_SIL:-sil}" campaign-merge "${shards[@]}" --out "$out/merged"

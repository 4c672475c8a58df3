#!/usr/bin/env bash
# One shard of a Fluxpin campaign per Slurm array task.
#
#   sbatch --array=0-$((N-1)) deploy/slurm/campaign-array.sbatch CAMPAIGN.toml OUT_DIR
#
# Task K of N runs `sil campaign CAMPAIGN.toml --shard K/N` into OUT_DIR/shard-K,
# with as many workers as the task has CPUs. deploy/slurm/submit.sh submits this
# array and the merge job (merge.sbatch) that depends on it.
# Environment: FLUXPIN_SIL (absolute path to sil; default: sil on PATH). plant-sim
# and fsw are found next to sil, or through FLUXPIN_PLANT_SIM_BIN / FLUXPIN_FSW_BIN.
#SBATCH --job-name=fluxpin-campaign
#SBATCH --cpus-per-task=2
#SBATCH --output=fluxpin-campaign-%A_%a.out
set -euo pipefail
campaign=${1:?usage: campaign-array.sbatch CAMPAIGN.toml OUT_DIR}
out=${2:?usage: campaign-array.sbatch CAMPAIGN.toml OUT_DIR}
: "${SLURM_ARRAY_TASK_ID:?run this as a job array: sbatch --array=0-N ...}"
# Shards are numbered from the array's first index, whatever --array says.
n=$(( SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1 ))
k=$(( SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN ))
if [ -n "${SLURM_ARRAY_TASK_STEP:-}" ] && [ "${SLURM_ARRAY_TASK_STEP}" != 1 ]; then
  echo "campaign-array: use a contiguous array (--array=0-N), not a step" >&2; exit 2
fi
exec "${FLUXPIN_SIL:-sil}" campaign "$campaign" --shard "$k/$n" \
  --out "$out/shard-$k" --jobs "${SLURM_CPUS_PER_TASK:-1}"

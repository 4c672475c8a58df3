#!/usr/bin/env bash
# Submits a Fluxpin campaign to Slurm: an N-task job array (one shard each) and a
# merge job that depends on it (afterok). Prints "ARRAY_JOB_ID MERGE_JOB_ID".
#
#   deploy/slurm/submit.sh [--wait] CAMPAIGN.toml OUT_DIR N [extra sbatch options...]
#
# --wait: block until the merge job has finished; exit with its status.
# OUT_DIR/merged then holds runs.csv, summary.json and the plots; the job logs go
# to OUT_DIR/logs. FLUXPIN_SIL names the sil executable (default: sil on PATH);
# it is resolved to an absolute path here, since jobs may start elsewhere.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
wait=
if [ "${1:-}" = --wait ]; then wait=--wait; shift; fi
campaign=${1:?usage: submit.sh [--wait] CAMPAIGN.toml OUT_DIR N [sbatch options]}
out=${2:?usage: submit.sh [--wait] CAMPAIGN.toml OUT_DIR N [sbatch options]}
n=${3:?usage: submit.sh [--wait] CAMPAIGN.toml OUT_DIR N [sbatch options]}
shift 3
sil=${FLUXPIN_SIL:-$(command -v sil || true)}
[ -x "$sil" ] || { echo "submit.sh: set FLUXPIN_SIL to the sil executable" >&2; exit 2; }
export FLUXPIN_SIL=$(cd "$(dirname "$sil")" && pwd)/$(basename "$sil")
campaign=$(cd "$(dirname "$campaign")" && pwd)/$(basename "$campaign")
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
array=$(sbatch --parsable --export=ALL --array=0-$(( n - 1 )) \
  --output="$out/logs/shard-%a.out" "$@" "$here/campaign-array.sbatch" "$campaign" "$out")
array=${array%%;*}
if [ -n "$wait" ]; then
  echo "$array (merge: waiting)"
  sbatch --parsable --wait --export=ALL --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
    --output="$out/logs/merge.out" "$@" "$here/merge.sbatch" "$out" "$n"
else
  merge=$(sbatch --parsable --export=ALL --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
    --output="$out/logs/merge.out" "$@" "$here/merge.sbatch" "$out" "$n")
  echo "$array ${merge%%;*}"
fi

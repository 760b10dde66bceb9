#!/usr/bin/env bash
# One shard of a sweep per Slurm array task. Submit with submit.sh (it queues the merge after
# every task has succeeded), or alone:  sbatch --array=1-16 sweep-array.sh
#
# Each task runs the deterministic slice of the batches that --shard auto reads from
# SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT and SLURM_ARRAY_TASK_MIN, into its own
# directory; merge.sh joins them. A task that died is re-run with --resume.
#SBATCH --job-name=spinx-sweep
#SBATCH --array=1-16
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=spinx-sweep-%A_%a.log
set -euo pipefail

# What to run, where the database is and where the shards go: edit, or set them at submission
# (sbatch --export=ALL,SCENARIO=...,OUT=...).
SPINX="${SPINX:-spinx}"
SCENARIO="${SCENARIO:-scenarios/map-rudder-aileron.toml}"
OUT="${OUT:-out/map-rudder-aileron}"
export SPINX_DB="${SPINX_DB:-$HOME/gtm-t2}"
# Rayon uses the cores Slurm gave this task, not the whole node.
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-${RAYON_NUM_THREADS:-}}"
[ -n "$RAYON_NUM_THREADS" ] || unset RAYON_NUM_THREADS

"$SPINX" sweep "$SCENARIO" --shard auto --resume --out "$OUT/shards/$SLURM_ARRAY_TASK_ID"

#!/usr/bin/env bash
# Joins the shards of sweep-array.sh into OUT/merged (results.csv, summary.json; with
# FORMAT=mat also results.mat). submit.sh queues it with --dependency=afterok on the array.
#SBATCH --job-name=spinx-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:20:00
#SBATCH --output=spinx-merge-%j.log
set -euo pipefail

SPINX="${SPINX:-spinx}"
OUT="${OUT:-out/map-rudder-aileron}"
FORMAT="${FORMAT:-csv}"

"$SPINX" merge "$OUT"/shards/* --out "$OUT/merged" --format "$FORMAT"

#!/usr/bin/env bash
# Submits the sweep as an array job, then the merge, which starts only once every array task
# has ended successfully (afterok). Pass sbatch options through the environment, e.g.
#   SCENARIO=scenarios/map-elevator-cg.toml OUT=out/elevator-cg SPINX_DB=/data/gtm-t2 ./submit.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
array=$(sbatch --parsable --export=ALL "$here/sweep-array.sh")
sbatch --export=ALL --dependency="afterok:${array%%;*}" "$here/merge.sh"

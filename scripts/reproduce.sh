#!/usr/bin/env bash
# Regenerates results/ (the same as `cargo run --release -- reproduce`): the thesis runs for
# five blending methods, the with-spin aileron sensitivity, the maps and their summaries.
set -euo pipefail
cd "$(dirname "$0")/.."
exec cargo run --release --quiet -- reproduce "$@"

#!/usr/bin/env bash
# The device check: the first thing to run when a GPU machine is lent (issue 23). One script,
# sized to finish within 8 minutes on one H100-class GPU with 16 cores beside it:
#   1. build; list the adapters and where each kind of study runs;
#   2. `spinx verify`: coefficients, short horizons and full runs, GPU against CPU;
#   3. `spinx verify --study`: f32 against f64 on samples of the shipped studies (the table of
#      results/gpu-agreement.md, at device size);
#   4. `bench --gpu` over 1k to 1M lanes (short trajectories, so the CPU column stays quick);
#   5. the settled uncertainty Monte Carlo (10,000 runs), the refined fine map and the recovery
#      modes (control schedules), each on the GPU and on the CPU in the same run (`bench
#      --sweep`: steps/s, occupancy, dispatches and bytes per 1000 runs, label agreement, the
#      GPU/CPU ratio).
# Every step prints as it goes, so a run cut short still tells what it measured.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
step() { echo; echo "== $* ($(date +%T))"; }
step build
cargo build --release --quiet
bin=target/release/spinx
step devices
"$bin" devices
step verify
"$bin" verify --points 2000 --runs 256 --seconds 40
step "verify --study (512 runs each)"
"$bin" verify --runs 512 --study scenarios/thesis-runs.toml scenarios/mc-uncertainty-b32r2.toml \
  scenarios/map-rudder-aileron-fine.toml scenarios/map-cg-aileron-b32r2.toml \
  scenarios/recovery-modes.toml
step "bench --gpu, 1k to 1M lanes"
"$bin" bench --gpu --sizes 1024,16384,131072,1048576 --gpu-seconds 0.2
step "settled uncertainty Monte Carlo, 10,000 runs, GPU and CPU"
"$bin" bench --sweep scenarios/mc-uncertainty-b32r2.toml
step "the same, 16,384 lanes (runs refill lanes about 0.6 times each)"
"$bin" bench --sweep scenarios/mc-uncertainty-b32r2.toml --gpu-lanes 16384
step "refined fine map, GPU and CPU"
"$bin" bench --sweep scenarios/map-rudder-aileron-fine.toml
step "recovery modes (288 scheduled runs), GPU and CPU"
"$bin" bench --sweep scenarios/recovery-modes.toml
step done

#!/usr/bin/env bash
# On a machine with a real GPU: build, list the adapters, check GPU against CPU, pick the
# workgroup size by measurement, and print RK4 steps per second for the GPU and the CPU over
# ensembles of 1 to 65536 trajectories and 1k to 1M lanes (same run). Aims to finish within
# five minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
cargo build --release --quiet
bin=target/release/spinx
"$bin" devices
"$bin" verify --points 2000 --runs 256 --seconds 40
best=64 best_rate=0
for wg in 32 64 128 256; do
  rate=$(SPINX_WORKGROUP_SIZE=$wg "$bin" bench --gpu --sizes 65536 --gpu-seconds 2 \
    | awk '$1 == 65536 {print $2}')
  echo "workgroup size $wg: $rate GPU steps/s at 65536 trajectories"
  if awk -v a="$rate" -v b="$best_rate" 'BEGIN {exit !(a > b)}'; then best=$wg best_rate=$rate; fi
done
echo "best workgroup size: $best"
SPINX_WORKGROUP_SIZE=$best "$bin" bench --gpu --sizes 1,256,4096,65536 --gpu-seconds 2
# Lanes in flight, 1k to 1M (short trajectories, so the CPU column stays quick).
SPINX_WORKGROUP_SIZE=$best "$bin" bench --gpu --sizes 1024,16384,131072,1048576 --gpu-seconds 0.2
"$bin" bench

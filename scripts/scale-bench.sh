#!/usr/bin/env bash
# Sweep throughput (issue 11), all in one run on this machine: runs/s against the batch size,
# CPU scaling over threads, the savings of early termination and of refinement on the fine
# rudder x aileron map (apart and together), the fine map end to end, and, where a GPU adapter
# exists (a software one included), GPU throughput against lanes in flight.
# Usage: scripts/scale-bench.sh [WORKDIR]   (about 4 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-$(mktemp -d)}
mkdir -p "$work"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
cargo build --release --quiet
bin=target/release/spinx
fine=scenarios/map-rudder-aileron-fine.toml
full=$work/fine-full.toml
sed '/^\[sweep.refine\]/,/^axes/d' "$fine" > "$full"   # the same map, every point run

# sweep LABEL SCENARIO ARGS...: one sweep on the CPU path; prints runs, simulated s, wall s.
sweep() {
  local label=$1 sc=$2; shift 2
  local out="$work/$label"; rm -rf "$out"
  local t0; t0=$(date +%s%N)
  "$bin" sweep "$sc" --backend cpu --out "$out" "$@" >/dev/null 2>&1
  local t1; t1=$(date +%s%N)
  awk -F, -v label="$label" -v wall="$(( (t1 - t0) / 1000000 ))" '
    NR == 1 { for (i = 1; i <= NF; i++) if ($i == "t_end_s") c = i; next }
    { n++; s += $c }
    END { printf "%-34s %7d runs %10.0f simulated s %8.1f s wall %8.1f runs/s %9.0f RK4 steps/s\n",
          label, n, s, wall / 1000, n / (wall / 1000), s * 150 / (wall / 1000) }' \
    "$out/results.csv"
}

echo "== machine: $(nproc) cores; $(uname -m)"
echo "== runs/s against batch (full fine grid, stop = settled, all threads)"
for b in 8 64 4096; do sweep "batch $b" "$full" --batch "$b"; done
echo "== CPU scaling over threads (same sweep, batch 256)"
for n in $(seq 1 "$(nproc)"); do RAYON_NUM_THREADS=$n sweep "threads $n" "$full"; done
echo "== savings on the fine map (both CGs, four launches per point)"
sweep "full grid, duration" "$full" --stop duration
sweep "full grid, settled" "$full" --stop settled
sweep "refined, duration" "$fine" --stop duration
sweep "refined, settled" "$fine" --stop settled
echo "== the fine map end to end (refined, settled, both maps drawn)"
t0=$(date +%s%N)
"$bin" sweep "$fine" --backend cpu --out "$work/e2e" >/dev/null 2>&1
for cg in 15 25; do
  "$bin" map "$work/e2e/results.csv" --x controls.aileron_with_spin --y controls.rudder \
    --filter "cg_x=$cg" --out "$work/e2e/cg$cg.png" >/dev/null
done
t1=$(date +%s%N)
echo "fine map end to end: $(( (t1 - t0) / 1000000 )) ms"
if "$bin" devices | grep -q "^no Vulkan"; then
  echo "== no GPU adapter: GPU lanes not measured"
else
  echo "== GPU throughput against lanes in flight (0.1 s trajectories; the CPU in the same run)"
  "$bin" bench --gpu --sizes 1024,16384,131072,1048576 --gpu-seconds 0.1
fi

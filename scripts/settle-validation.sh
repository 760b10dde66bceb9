#!/usr/bin/env bash
# Early termination against full-length runs: every shipped sweep run twice on the CPU path,
# `--stop duration` and `--stop settled`, compared run by run. Prints the markdown table of
# results/README.md. Usage: scripts/settle-validation.sh [WORKDIR]   (about 20 s on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-$(mktemp -d)}
cargo build --release --quiet
echo "| sweep | runs | labels equal | max abs d mean alpha (deg) | max abs d Omega b/2V | simulated s full -> settled | cut |"
echo "|---|---|---|---|---|---|---|"
for sc in thesis-runs aileron-sensitivity map-aileron-effectiveness map-basin-b29r11 map-elevator-cg map-rudder-aileron; do
  for stop in duration settled; do
    rm -rf "$work/$sc-$stop"
    ./target/release/spinx sweep "scenarios/$sc.toml" --backend cpu --stop "$stop" \
      --out "$work/$sc-$stop" >/dev/null
  done
  python3 - "$work/$sc-duration/results.csv" "$work/$sc-settled/results.csv" "$sc" <<'PY'
import csv, sys
full = {r["index"]: r for r in csv.DictReader(open(sys.argv[1]))}
settled = {r["index"]: r for r in csv.DictReader(open(sys.argv[2]))}
spins = ("oscillatory", "steep_nonoscillatory", "flat")
same = da = dr = t_full = t_settled = 0.0
for k, a in full.items():
    b = settled[k]
    t_full += float(a["t_end_s"]); t_settled += float(b["t_end_s"])
    same += a["mode"] == b["mode"]
    if a["mode"] == b["mode"] and a["mode"] in spins:
        da = max(da, abs(float(a["mean_alpha_deg"]) - float(b["mean_alpha_deg"])))
        dr = max(dr, abs(float(a["mean_spin_rate_hat"]) - float(b["mean_spin_rate_hat"])))
n = len(full)
print(f"| {sys.argv[3]} | {n} | {100 * same / n:.1f}% | {da:.3f} | {dr:.4f} | "
      f"{t_full:.0f} -> {t_settled:.0f} | {t_full / t_settled:.2f}x |")
PY
done

#!/usr/bin/env bash
# Regenerates results/: the spin characteristics of the twelve free-spin runs of MODEL.md
# section 8 for every blending method, as a table and as JSON lines.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/spinx
out=results/thesis-runs
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for method in dir hykal kal2d exrr foo; do
  for f in scenarios/b*.toml; do
    sed "s/^method = \"hykal\"/method = \"$method\"/" "$f" > "$tmp/$(basename "$f")"
  done
  "$bin" run "$tmp"/b*.toml > "$out/$method.txt.tmp" && mv "$out/$method.txt.tmp" "$out/$method.txt"
  "$bin" run --json "$tmp"/b*.toml > "$out/$method.jsonl.tmp" && mv "$out/$method.jsonl.tmp" "$out/$method.jsonl"
  echo "wrote $out/$method.txt, $out/$method.jsonl"
done

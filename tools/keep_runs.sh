#!/usr/bin/env bash
# Copies what a sweep's finished runs measured (config.toml, metrics.csv, summary.json; no checkpoints) and the
# sweep's own files into DEST, so the figures in docs/results.md can be redrawn with `koop plot DEST` and the sweep
# resumed elsewhere: copy DEST back, and `koop sweep -o DEST ...` skips every run it holds.
#   tools/keep_runs.sh SWEEP_DIR DEST
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: tools/keep_runs.sh SWEEP_DIR DEST" >&2
  exit 2
fi
src=$1 dest=$2
[ -f "$src/sweep.toml" ] || { echo "keep_runs: $src holds no sweep (no sweep.toml)" >&2; exit 1; }
mkdir -p "$dest/runs"
for f in sweep.toml config.toml summary.md summary.csv; do
  [ -f "$src/$f" ] && cp "$src/$f" "$dest/$f"
done
kept=0
for run in "$src"/runs/*/; do
  run=${run%/}
  s="$run/summary.json"
  # An interrupted run's summary says so; only finished runs are kept.
  [ -f "$s" ] && ! grep -q '"interrupted": *true' "$s" || continue
  name=$(basename "$run")
  mkdir -p "$dest/runs/$name"
  cp "$run/config.toml" "$run/metrics.csv" "$s" "$dest/runs/$name/"
  kept=$((kept + 1))
done
echo "keep_runs: $kept finished runs of $src in $dest"

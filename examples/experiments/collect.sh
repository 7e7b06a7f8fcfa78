#!/bin/bash
# collect.sh RUN DEST: copy a training run's logs (never its dataset, labels or checkpoint arrays)
# into DEST for RESULTS.md: run.json, evaluations.jsonl/.csv, log.csv and the
# checkpoint's manifest (its configuration, step and task; the arrays it lists are not copied).
# plare report reads run.json, evaluations.jsonl and, for the task, the manifest.
set -euo pipefail
src=$1 dest=$2
mkdir -p "$dest/checkpoint"
for f in run.json evaluations.jsonl evaluations.csv log.csv; do
  [ -f "$src/$f" ] && cp "$src/$f" "$dest/$f"
done
cp "$src/checkpoint/manifest.json" "$dest/checkpoint/manifest.json"

#!/bin/bash
# collect-main.sh RUN TASK: copy a finished or partial `plare run main.yaml` folder's training
# logs into logs/main/TASK/METHOD/seedS (collect.sh: no datasets, labels or checkpoint arrays)
# and its stage records (arguments and summaries: the labels' rates, agreement and time) into
# logs/main/TASK/stages. Only training runs whose stage is done are copied.
set -euo pipefail
run=$1 task=$2
here=$(dirname "$(realpath "$0")")
dest=$here/logs/main/$task
mkdir -p "$dest/stages"
for st in "$run"/stages/*.json; do
  cp "$st" "$dest/stages/"
  name=$(basename "$st" .json)
  case $name in train-*) ;; *) continue ;; esac
  grep -q '"done": true' "$st" || continue
  m=${name#train-}; seed=${m##*-seed}; m=${m%-seed*}
  "$here/collect.sh" "$run/train/$m/seed$seed" "$dest/$m/seed$seed"
done

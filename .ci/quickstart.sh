#!/usr/bin/env bash
# The main job of the README: installs the dependencies, builds the plare program and runs a
# small end-to-end pipeline on the built-in point-mass task: generate behaviour data (expert plus
# a biased policy), label segment pairs with a VLM-like noisy teacher calibrated to Gemini's
# measured drawer-open rates, train CPL (PLARE's ignore-equal filter) and BC on them, and print
# both policies' success rates. A small network (64, 64) keeps it to about a minute on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
build=${PLARE_BUILD_DIR:-build/release}
plare_configure "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j"$(nproc)" --target plare_cli
plare="$build/bin/plare"
out=${PLARE_QUICKSTART_DIR:-out/quickstart}
rm -rf "$out" && mkdir -p "$out"
set -x
"$plare" generate --task point-mass --episodes 400 --seed 1 --out "$out/data"
"$plare" info --dataset "$out/data"
"$plare" label --dataset "$out/data" --pairs 2000 --segment-length 25 --teacher noisy \
  --accuracy 0.7002 --equal-rate 0.0303 --seed 2 --out "$out/labels"
"$plare" info --dataset "$out/labels"
train=(--dataset "$out/data" --labels "$out/labels" --hidden 64,64 --dropout 0.25 --steps 3000 --batch 32
       --lr 1e-3 --seed 1 --eval-every 0 --eval-episodes 50 --quiet)
"$plare" train "${train[@]}" --algo cpl --filter ignore-equal --bc-steps 1000 --warmup 500 --out "$out/cpl" --json > "$out/cpl.json"
"$plare" train "${train[@]}" --algo bc --out "$out/bc" --json > "$out/bc.json"
set +x
cpl=$(tail -n 1 "$out/cpl.json" | python3 -c 'import json,sys; print("%.1f" % (100 * json.load(sys.stdin)["eval"]["success_rate"]))')
bc=$(tail -n 1 "$out/bc.json" | python3 -c 'import json,sys; print("%.1f" % (100 * json.load(sys.stdin)["eval"]["success_rate"]))')
echo "point-mass success over 50 episodes: CPL ${cpl}%, BC ${bc}% (scripted expert 100%)"

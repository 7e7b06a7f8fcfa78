#!/usr/bin/env bash
# The main job of the README: installs the dependencies, builds the plare program and runs a
# small end-to-end pipeline on the built-in point-mass task: generate behaviour data, label
# segment pairs with a VLM-like noisy teacher calibrated to Gemini's measured drawer-open rates,
# and print what came out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
build=${PLARE_BUILD_DIR:-build/release}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" > "$build.configure.log" 2>&1 \
  || { cat "$build.configure.log"; exit 1; }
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

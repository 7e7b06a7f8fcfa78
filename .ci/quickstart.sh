#!/usr/bin/env bash
# The main job of the README: installs the dependencies, builds the plare program and runs the
# quickstart preset (examples/configs/quickstart.yaml) end to end with `plare run`: drawer-open
# on MuJoCo, a small behaviour dataset, labels from a noisy teacher at Gemini's measured
# drawer-open rates (70.02 % accuracy, 3.03 % equal) and from the oracle, then PLARE (CPL on the
# teacher's labels, equal ones masked), BC and oracle CPL with 2 seeds each, evaluated as CPL
# does, and prints the report's table. Rerunning `plare run` on the same folder resumes it.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
build=${PLARE_BUILD_DIR:-build/release}
plare_configure "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j"$(nproc)" --target plare_cli
plare="$build/bin/plare"
out=${PLARE_QUICKSTART_DIR:-out/quickstart}
rm -rf "$out"
set -x
"$plare" run examples/configs/quickstart.yaml --out "$out" --quiet

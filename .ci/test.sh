#!/usr/bin/env bash
# The test command of the README: installs the dependencies, builds plare in Release with
# warnings as errors, and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
build=${PLARE_BUILD_DIR:-build/release}
mkdir -p "$build"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DPLARE_WERROR=ON -DPLARE_BUILD_BENCHMARKS=ON "${launcher[@]}" > "$build/configure.log" 2>&1 \
  || { cat "$build/configure.log"; exit 1; }
grep -E "plare components" "$build/configure.log" || true
cmake --build "$build" -j"$(nproc)"
cd "$build"
ctest --output-on-failure --no-tests=error -j"$(nproc)" --timeout 300 "$@"

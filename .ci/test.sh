#!/usr/bin/env bash
# The test command of the README: installs the dependencies, builds plare in Release with
# warnings as errors, and runs the whole test suite except the `slow` tier (the kill -9 loops,
# run by .ci/slow.sh on the same build).
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
build=${PLARE_BUILD_DIR:-build/release}
plare_configure "$build" -DCMAKE_BUILD_TYPE=Release -DPLARE_WERROR=ON -DPLARE_BUILD_BENCHMARKS=ON
cmake --build "$build" -j"$(nproc)"
cd "$build"
ctest --output-on-failure --no-tests=error -j"$(nproc)" --timeout 300 -LE slow "$@"

#!/usr/bin/env bash
# The `slow` test tier: kill -9 loops at random moments of plare train, generate and label
# (about a minute on 2 cores), and the installed-package consumers that compile much
# (package.headers: every header alone; package.deploy: examples/deploy). Reuses
# the Release build of .ci/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
build=${PLARE_BUILD_DIR:-build/release}
plare_configure "$build" -DCMAKE_BUILD_TYPE=Release -DPLARE_WERROR=ON -DPLARE_BUILD_BENCHMARKS=ON
cmake --build "$build" -j"$(nproc)"
cd "$build"
# two at a time: the kill loops wait on their subprocesses, the package tests compile
ctest --output-on-failure --no-tests=error -j"$(nproc)" --timeout 600 -L slow "$@"

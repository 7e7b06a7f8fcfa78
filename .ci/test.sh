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
# the OpenMP tests fail if the products do not run on the oneDNN installed above
export PLARE_TEST_EXPECT_GEMM=onednn
# twice as many tests at once as cores: much of the suite waits rather than computes (the HTTP
# tests' client timeouts and the fake's slow answers, subprocesses, cmake runs of the package
# tests); 72/72 passed this way at a load average of 8
ctest --output-on-failure --no-tests=error -j"$(($(nproc) * 2))" --timeout 300 -LE slow "$@"

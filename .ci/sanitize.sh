#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of the tests labelled `fast` or `sanitize`
# (run).
# Warnings as errors are checked by the Release build (.ci/test.sh); here they are off, because
# GCC 12's -Wmaybe-uninitialized with the sanitizers fires inside libstdc++'s <regex>
# (reached through xtensor's npy header), which is not our code.
# -O0 -g1: no optimiser (ASan sees every access as written) and line tables only; the build is
# what costs here, and measured on a clean clone it took 387 s against 834 s at -O1 -g, while
# the 21 tests took 23 s against 12 s.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
build=${PLARE_SANITIZE_BUILD_DIR:-build/sanitize}
plare_configure "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O0 -g1" \
  -DPLARE_SANITIZE=ON -DPLARE_WERROR=OFF -DPLARE_BUILD_BENCHMARKS=OFF -DPLARE_BUILD_EXAMPLES=ON
cmake --build "$build" -j"$(nproc)" --target plare_fast_tests
cd "$build"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --output-on-failure --no-tests=error -j"$(nproc)" -L '^(fast|sanitize)$' "$@"

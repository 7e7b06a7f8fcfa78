#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of the tests labelled `fast`.
# Warnings as errors are checked by the Release build (.ci/test.sh); here they are off, because
# GCC 12's -Wmaybe-uninitialized under -O1 and the sanitizers fires inside libstdc++'s <regex>
# (reached through xtensor's npy header), which is not our code.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
build=${PLARE_SANITIZE_BUILD_DIR:-build/sanitize}
mkdir -p "$build"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DPLARE_SANITIZE=ON -DPLARE_WERROR=OFF -DPLARE_BUILD_BENCHMARKS=OFF -DPLARE_BUILD_EXAMPLES=ON "${launcher[@]}" > "$build/configure.log" 2>&1 \
  || { cat "$build/configure.log"; exit 1; }
cmake --build "$build" -j"$(nproc)" --target plare_fast_tests
cd "$build"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --output-on-failure --no-tests=error -j"$(nproc)" -L fast "$@"

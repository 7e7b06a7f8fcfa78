#!/usr/bin/env bash
# ThreadSanitizer over the tests of concurrent code (label `tsan`: the label store's writer
# thread, labelling runs and their store, the HTTP client's I/O thread against the loopback
# fake servers of the Gemini, OpenAI-compatible and Batch API teachers, the regret teacher's
# thread pool), built as target plare_tsan_tests alone.
# OpenMP is off in this build (PLARE_OPENMP=OFF): libgomp is not built with TSan, so its
# barriers are invisible to it and every OpenMP region would report false races; without
# OpenMP the parallel loops (core/parallel.hpp) are plain calls, and libgomp needs no
# suppression. One stated suppression (.ci/tsan.supp): Debian's compiled cpp-httplib, which only
# the tests' fake servers use. -O1 -g1 keeps the build small (CI's budget); halt_on_error makes a
# report fail the test. Measured on the shared 2-core machine (load 11-13) from an empty build
# folder, ccache off: build 956 s, tests 126 s (tests/fuzz/README.md, "ThreadSanitizer").
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/lib.sh
root=$PWD
build=${PLARE_TSAN_BUILD_DIR:-build/tsan}
start=$(date +%s)
plare_configure "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DPLARE_TSAN=ON -DPLARE_OPENMP=OFF -DPLARE_WERROR=OFF -DPLARE_BUILD_BENCHMARKS=OFF \
  -DPLARE_BUILD_EXAMPLES=OFF -DPLARE_INSTALL=OFF
cmake --build "$build" -j"$(nproc)" --target plare_tsan_tests
built=$(date +%s)
echo "tsan build took $((built - start)) s"
cd "$build"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:exitcode=66:suppressions=$root/.ci/tsan.supp"
# TSan runs the code 5-15x slower: the fake-server tests stretch their client timeout and the
# fake's slow answer by this factor (tests/http/fake_gemini.hpp, time_scale)
export PLARE_TEST_TIME_SCALE=4
ctest --output-on-failure --no-tests=error -j"$(nproc)" -L '^tsan$' "$@"
echo "tsan tests took $(($(date +%s) - built)) s"

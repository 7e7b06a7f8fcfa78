#!/usr/bin/env bash
# The fuzz targets' corpus replay (issue 22; tests/fuzz/README.md): builds the libFuzzer targets
# with Clang, ASan and UBSan, then runs each on every input of its committed corpus
# (tests/fuzz/corpus/<target>/: the seeds plare's writers and numpy / h5py wrote, and every
# input that once crashed a parser), once each, with the soak's limits: 10 s per input
# (-timeout) and 2 GB (-rss_limit_mb). Any crash, sanitizer report, hang or OOM fails the job.
# No mutation here: that is the soak (tests/fuzz/soak.sh), run by hand.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh fuzz
source .ci/lib.sh
build=${PLARE_FUZZ_BUILD_DIR:-build/fuzz}
start=$(date +%s)
CXX=clang++-14 plare_configure "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DPLARE_BUILD_FUZZERS=ON -DPLARE_BUILD_TESTS=OFF \
  -DPLARE_BUILD_EXAMPLES=OFF -DPLARE_BUILD_BENCHMARKS=OFF -DPLARE_INSTALL=OFF -DPLARE_NATIVE=OFF \
  -DPLARE_OPENMP=OFF -DPLARE_WERROR=OFF
cmake --build "$build" -j"$(nproc)" --target plare_fuzzers
built=$(date +%s)
echo "fuzz build took $((built - start)) s"
# allocator_may_return_null: an impossible request (libhdf5 asked for 32 PB on a damaged file,
# README finding 13) returns NULL as without ASan; plare's own still fail (std::bad_alloc)
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0
targets=0
inputs=0
for exe in "$build"/tests/fuzz/plare_fuzz_*; do
  t=${exe##*/plare_fuzz_}
  [ "$t" = seeds ] && continue
  corpus=tests/fuzz/corpus/$t
  [ -d "$corpus" ] || { echo "fuzz: $t has no corpus in $corpus" >&2; exit 1; }
  files=("$corpus"/*)
  t0=$(date +%s%N)
  if ! "$exe" -timeout=10 -rss_limit_mb=2048 "${files[@]}" > "$build/replay-$t.log" 2>&1; then
    tail -n 60 "$build/replay-$t.log"
    echo "fuzz: $t failed on its corpus (log: $build/replay-$t.log)" >&2
    exit 1
  fi
  echo "fuzz: $t replayed ${#files[@]} inputs in $((($(date +%s%N) - t0) / 1000000)) ms"
  targets=$((targets + 1))
  inputs=$((inputs + ${#files[@]}))
done
[ "$targets" -gt 0 ] || { echo "fuzz: no fuzz targets were built" >&2; exit 1; }
echo "fuzz replay: $inputs inputs over $targets targets in $(($(date +%s) - built)) s"

#!/usr/bin/env bash
# The documented soak (tests/fuzz/README.md): one target, SECONDS long (600 by default), at
# nice 10 on one core, from the committed seeds, with the limits that make hangs and OOM
# findings: -timeout (seconds per input) and -rss_limit_mb. New inputs go to
# build/fuzz/soak/<target>/corpus, crashes to build/fuzz/soak/<target>/, the log to
# build/fuzz/soak/<target>.log (the last lines give exec/s, cov and ft).
# Usage: tests/fuzz/soak.sh TARGET [SECONDS [libFuzzer options...]]   (after .ci/fuzz.sh or a
# build of build/fuzz). The hdf5 target's soak adds `-fork=1 -ignore_crashes=1`: it keeps going
# past the crashes inside libhdf5 (README, finding 14), each saved to build/fuzz/soak/hdf5/.
set -euo pipefail
cd "$(dirname "$0")/../.."
target=$1
seconds=${2:-600}
shift $(($# < 2 ? $# : 2))
build=${PLARE_FUZZ_BUILD_DIR:-build/fuzz}
out=$build/soak/$target
mkdir -p "$out/corpus"
# allocator_may_return_null: an impossible request (libhdf5 asked for 32 PB on a damaged file,
# README finding 13) returns NULL as without ASan; plare's own still fail (std::bad_alloc)
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0
exec nice -n 10 "$build/tests/fuzz/plare_fuzz_$target" -max_total_time="$seconds" -timeout=10 \
  -rss_limit_mb=2048 -max_len=32768 -print_final_stats=1 -artifact_prefix="$out/" \
  "$@" "$out/corpus" "tests/fuzz/corpus/$target" > "$build/soak/$target.log" 2>&1

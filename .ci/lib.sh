# Shared by the .ci scripts (sourced, not run): install the dependencies once, then configure a
# build folder with ccache when present. Usage: plare_configure BUILD_DIR [cmake options...]
# OpenBLAS chooses its kernels from the CPU unless OPENBLAS_CORETYPE says otherwise; an
# inherited one (this workplace's machine image sets Haswell on AVX-512 CPUs) makes plare keep
# Eigen's products (nn/gemm.hpp), and CI is to build, test and run the BLAS path
unset OPENBLAS_CORETYPE
plare_configure() {
  local build=$1
  shift
  bash "$(dirname "${BASH_SOURCE[0]}")/install-deps.sh"
  mkdir -p "$build"
  local launcher=() generator=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  # Ninja for a new build folder (its .ninja_log feeds .ci/compile_report.sh); a folder made
  # before keeps the generator it has (CMake refuses to change it)
  if [ ! -f "$build/CMakeCache.txt" ] && command -v ninja >/dev/null; then generator=(-G Ninja); fi
  # the tests' precompiled header: ccache caches its users only with these
  export CCACHE_SLOPPINESS=pch_defines,time_macros
  cmake -S . -B "$build" "${generator[@]}" "$@" "${launcher[@]}" > "$build/configure.log" 2>&1 \
    || { cat "$build/configure.log"; return 1; }
  grep -E "plare components" "$build/configure.log" || true
}

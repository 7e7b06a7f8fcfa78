# Shared by the .ci scripts (sourced, not run): install the dependencies once, then configure a
# build folder with ccache when present. Usage: plare_configure BUILD_DIR [cmake options...]
plare_configure() {
  local build=$1
  shift
  bash "$(dirname "${BASH_SOURCE[0]}")/install-deps.sh"
  mkdir -p "$build"
  local launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S . -B "$build" "$@" "${launcher[@]}" > "$build/configure.log" 2>&1 \
    || { cat "$build/configure.log"; return 1; }
  grep -E "plare components" "$build/configure.log" || true
}

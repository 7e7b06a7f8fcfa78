#!/usr/bin/env bash
# Installs plare's build and test dependencies from Debian 12's packages (idempotent: does
# nothing when they are all present). Run as root. `install-deps.sh fuzz` adds what the fuzz
# job alone needs (.ci/fuzz.sh: Clang and its libFuzzer and sanitizer runtimes).
set -euo pipefail
packages=(
  build-essential cmake pkg-config ccache ninja-build
  libeigen3-dev                       # plare::core
  libdnnl-dev libopenblas-openmp-dev  # the products of plare's executables (PLARE_GEMM=auto: oneDNN float, OpenBLAS double; nn/gemm.hpp)
  libxtensor-dev xtl-dev nlohmann-json3-dev   # plare::io
  libstb-dev                          # plare::image
  gnuplot-nox                         # plare report: the plots (the tables print without it)
  libmujoco-dev libosmesa6-dev        # plare::mujoco (headless rendering through OSMesa)
  libqhull-dev                        # ... whose CMake target names /usr/include/libqhull_r (Debian 12 does not depend on it): consumers of the installed package need it
  libcurl4-openssl-dev                # plare::http
  libcpp-httplib-dev                  # loopback fake VLM server in the tests
  doctest-dev libbenchmark-dev libcli11-dev
  libyaml-cpp-dev                     # plare run CONFIG.yaml (the program's YAML configurations)
  libzip-dev                          # plare::npz (CPL's and PLARE's .npz segment files)
  libhdf5-dev                         # plare::hdf5 (Minari and D4RL datasets)
  python3-numpy                       # the tests check that numpy reads what we write
  python3-h5py                        # ... and that h5py reads our HDF5 (the tests write fixtures with both)
  clang-format                        # the format.check test (.clang-format, Debian's clang-format 14)
)
for group in "$@"; do
  case $group in
    fuzz) packages+=(clang-14 libclang-rt-14-dev) ;;  # libFuzzer (-fsanitize=fuzzer), ASan, UBSan
    *) echo "install-deps.sh: unknown group '$group' (known: fuzz)" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

// SPDX-License-Identifier: MIT
// LD_PRELOADed into `plare import` by test_formats_cli: libhdf5's H5Fopen replaced by one that
// dies of SIGSEGV, as Debian's libhdf5 1.10.8 can inside H5Dopen2 on a damaged file
// (tests/fuzz/README.md, finding 14), so that the program's answer to a crash inside libhdf5 is
// tested on a real crash of a real process.
#include <csignal>
#include <cstdint>

extern "C" std::int64_t H5Fopen(const char*, unsigned, std::int64_t) {
  std::raise(SIGSEGV);
  return -1;
}

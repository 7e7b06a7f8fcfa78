// SPDX-License-Identifier: MIT
// libFuzzer target: HDF5 files as Minari (main_data.hdf5) and D4RL datasets. HDF5 itself is
// Debian's uninstrumented libhdf5: ASan sees its crashes (SEGV) but not its out-of-bounds reads.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "plare/hdf5/minari.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto file = plare_fuzz::scratch() / "main_data.hdf5";
  plare_fuzz::write_file(file, bytes);
  plare_fuzz::expect_clean_failure([&] { (void)plare::hdf5::read_minari<float>(file); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::hdf5::read_d4rl<double>(file); });
  return 0;
}

// SPDX-License-Identifier: MIT
// libFuzzer target: npy headers and arrays (io::read_npy_header, io::read_npy) on any bytes.
#include <cstdint>
#include <sstream>
#include <string>

#include "fuzz_util.hpp"
#include "plare/io/npy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  plare_fuzz::expect_clean_failure([&] {
    std::istringstream in(bytes);
    (void)plare::io::read_npy_header(in, "input.npy", "field");
  });
  const auto file = plare_fuzz::scratch() / "input.npy";
  plare_fuzz::write_file(file, bytes);
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::read_npy<double>(file, "field"); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::read_npy<float>(file, "f", {-1, 3}); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::read_npy<std::int64_t>(file, "i"); });
  plare_fuzz::expect_clean_failure(
      [&] { (void)plare::io::read_npy<std::uint8_t>(file, "u", {-1}); });
  return 0;
}

// SPDX-License-Identifier: MIT
// libFuzzer target: .npz archives (npz::npz_reader over libzip, every member decoded as an
// npy array) and CPL's segment files (npz::read_cpl_npz).
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "plare/npz/cpl_npz.hpp"
#include "plare/npz/npz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto file = plare_fuzz::scratch() / "input.npz";
  plare_fuzz::write_file(file, bytes);
  plare_fuzz::expect_clean_failure([&] {
    const plare::npz::npz_reader z(file);
    (void)z.list_keys();
    for (const auto& k : z.keys()) {
      plare_fuzz::expect_clean_failure([&] { (void)z.header(k); });
      plare_fuzz::expect_clean_failure([&] { (void)z.read<double>(k); });
      plare_fuzz::expect_clean_failure([&] { (void)z.read<std::int64_t>(k); });
    }
  });
  plare_fuzz::expect_clean_failure([&] {
    const auto d = plare::npz::read_cpl_npz<float>(file);
    if (const auto key = plare::npz::default_label_key(d))
      (void)plare::npz::cpl_preferences(d, *key);
  });
  return 0;
}

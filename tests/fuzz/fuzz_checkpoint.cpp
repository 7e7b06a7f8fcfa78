// SPDX-License-Identifier: MIT
// libFuzzer target: checkpoints (manifest v1 and v2, the policy's arrays). The input is a packed
// folder (fuzz_util.hpp), loaded as a policy in both precisions and as a training config.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "plare/io/checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto dir = plare_fuzz::scratch() / "checkpoint";
  plare_fuzz::unpack_folder(dir, bytes);
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::load_policy<float>(dir); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::load_policy<double>(dir); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::read_checkpoint_config(dir); });
  return 0;
}

// SPDX-License-Identifier: MIT
// libFuzzer target: artifact manifests and the folders they describe. The input is a packed
// folder (fuzz_util.hpp); it is loaded as a trajectory dataset and as a preference dataset
// (read_manifest, manifest_files' size and CRC-32C list, get_field, the arrays it names,
// annotations.jsonl), after the recovery of an interrupted write that every load starts with.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "plare/io/dataset_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto dir = plare_fuzz::scratch() / "artifact";
  plare_fuzz::unpack_folder(dir, bytes);
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::load_dataset<float>(dir); });
  plare_fuzz::expect_clean_failure([&] { (void)plare::io::load_preferences(dir); });
  plare_fuzz::expect_clean_failure([&] {
    const auto m = plare::io::read_manifest(dir, "plare.trajectories", 2);
    plare::io::verify_artifact(dir, m);
    (void)plare::io::artifact_digest(m);
  });
  return 0;
}

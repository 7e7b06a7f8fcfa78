// SPDX-License-Identifier: MIT
#pragma once

#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

namespace plare_test {
/// A fresh empty directory under the test binary dir, removed at scope exit.
struct temp_dir {
  std::filesystem::path path;
  explicit temp_dir(const std::string& name) {
    path = std::filesystem::path(PLARE_TEST_BINARY_DIR) /
           ("tmp_" + name + "_" + std::to_string(std::random_device{}()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~temp_dir() { std::filesystem::remove_all(path); }
};
/// The python with numpy, if the build found one (else empty).
inline std::string numpy_python() {
  const char* p = std::getenv("PLARE_NUMPY_PYTHON");
  return p ? p : "";
}
}  // namespace plare_test

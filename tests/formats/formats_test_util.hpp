// SPDX-License-Identifier: MIT
// Helpers of the format tests: a temporary folder, and Debian's python (numpy, h5py) run on a
// script written into it.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace plare_formats_test {
namespace fs = std::filesystem;

struct temp_dir {
  fs::path path;
  explicit temp_dir(const std::string& name) {
    path = fs::path(PLARE_TEST_BINARY_DIR) /
           ("tmp_" + name + "_" + std::to_string(std::random_device{}()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~temp_dir() { fs::remove_all(path); }
};

/// The python with numpy (PLARE_NUMPY_PYTHON) or h5py (PLARE_H5PY_PYTHON), empty if none.
inline std::string python_with(const char* var) {
  const char* p = std::getenv(var);
  return p ? p : "";
}

struct python_result {
  int code = -1;
  std::string out;
};

/// Runs `python` on `script` (written to dir/name.py) with `args`; stdout and stderr captured.
inline python_result run_python(const std::string& python, const fs::path& dir,
                                const std::string& name, const std::string& script,
                                const std::string& args = "") {
  const fs::path py = dir / (name + ".py"), out = dir / (name + ".out");
  std::ofstream(py) << script;
  const std::string cmd = python + " " + py.string() + " " + args + " > " + out.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  python_result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  r.out.assign(std::istreambuf_iterator<char>(in), {});
  return r;
}
inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
}  // namespace plare_formats_test

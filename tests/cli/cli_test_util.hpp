// SPDX-License-Identifier: MIT
// Running the plare program from tests: real processes, real files.
#pragma once

#include <doctest/doctest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

namespace plare_cli_test {
namespace fs = std::filesystem;

struct run_result {
  int code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

/// Runs `program args`, capturing its output.
inline run_result run_program(const std::string& program, const std::string& args) {
  const fs::path dir = fs::path(PLARE_TEST_BINARY_DIR);
  // per-process capture files: test executables of this folder run in parallel under ctest -j
  const std::string tag = std::to_string(::getpid());
  const auto o = dir / ("cli_out_" + tag + ".txt"), e = dir / ("cli_err_" + tag + ".txt");
  const std::string cmd = program + " " + args + " > " + o.string() + " 2> " + e.string();
  const int status = std::system(cmd.c_str());
  run_result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  r.out = slurp(o);
  r.err = slurp(e);
  fs::remove(o);
  fs::remove(e);
  return r;
}

/// Runs the plare program.
inline run_result run(const std::string& args) { return run_program(PLARE_CLI_PATH, args); }

/// Starts the plare program as a child process (output discarded) for a kill -9 loop to SIGKILL;
/// `exec`, so the pid is the program's own and not a shell's.
inline pid_t spawn_plare(const std::string& args) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string cmd =
        "exec " + std::string(PLARE_CLI_PATH) + " " + args + " > /dev/null 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

/// Runs the plare program in `dir`, so relative paths in `args` are inside it.
inline run_result run_in(const fs::path& dir, const std::string& args) {
  return run_program("cd " + dir.string() + " && " + std::string(PLARE_CLI_PATH), args);
}

inline std::string slurp_binary(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

inline nlohmann::json last_json_line(const std::string& out) {
  auto end = out.find_last_not_of('\n');
  auto start = out.rfind('\n', end);
  return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1,
                                          end - (start == std::string::npos ? 0 : start + 1) + 1));
}

struct temp_dir {
  fs::path path;
  temp_dir() {
    path = fs::path(PLARE_TEST_BINARY_DIR) / ("cli_" + std::to_string(std::random_device{}()));
    fs::create_directories(path);
  }
  ~temp_dir() { fs::remove_all(path); }
};
}  // namespace plare_cli_test

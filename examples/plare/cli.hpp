// SPDX-License-Identifier: MIT
// Shared parts of the `plare` program: the subcommand registry, JSON summaries, the progress bar.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <functional>
#include <nlohmann/json.hpp>
#include <plare/core/build_info.hpp>
#include <string>
#include <vector>

namespace plare_cli {

/// What a subcommand's run returns: a JSON summary, printed as the last line with --json.
using summary = nlohmann::json;

/// A subcommand: its name and one-line help, a function that declares its options on the
/// CLI11 subcommand and returns the function that runs it.
struct command {
  std::string name;
  std::string help;
  std::function<std::function<summary()>(CLI::App&)> setup;
};

inline std::vector<command>& registry() {
  static std::vector<command> commands;
  return commands;
}

/// Static registration: `static plare_cli::registrar reg{{"name", "help", setup}};` in cmd_*.cpp.
struct registrar {
  explicit registrar(command c) { registry().push_back(std::move(c)); }
};

/// Global flags every subcommand honours.
struct global_options {
  bool json = false;   ///< the last line of output is one JSON object
  bool quiet = false;  ///< no progress bar, even on a terminal
  /// `plare run`'s check before anything runs: a subcommand's run checks the options it can
  /// without its input files (`preflight_task` stands for the dataset's task) and returns
  /// without writing anything.
  bool preflight = false;
  std::string preflight_task;
};
global_options& options();

/// The build facts of `plare version` (instruction set, CPU, OpenMP, threads, precision), for
/// every summary that reports a speed.
nlohmann::json build_summary();

/// Numbers given on the command line (or in a `plare run` configuration): floating options
/// finite, unsigned ones not negative. A usage_error naming the option otherwise.
void check_numeric_options(const CLI::App& sub);

/// What `plare run` checks of a YAML configuration before any stage runs (every key, then each
/// stage's options as its command checks them without its inputs), and of a sweep file (its
/// grid, then every unit's configuration); both write nothing. A bad file is a plare::error
/// naming the file, the key and the line. The YAML fuzz target calls these
/// (tests/fuzz/fuzz_config.cpp); defined in cmd_run.cpp (built with yaml-cpp).
void check_run_config(const std::string& file);
void check_run_sweep(const std::string& file);

/// Human output goes to stdout unless --json, which keeps stdout for the one JSON line.
void say(const std::string& line);

/// A warning on stderr ("plare: warning: ..."), also with --json and --quiet: something the
/// user must know about the run (it does not stop it).
void warn(const std::string& line);

/// A progress bar on stderr with rate and ETA; silent when stderr is not a terminal or --quiet.
class progress {
 public:
  progress(std::string label, long long total);
  ~progress();
  progress(const progress&) = delete;
  progress& operator=(const progress&) = delete;
  /// Sets the count done, with an optional status text ("loss 0.42 acc 0.81").
  void update(long long done, const std::string& status = {});
  void finish();

 private:
  std::string label_;
  long long total_;
  long long done_ = 0;
  bool enabled_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace plare_cli

// SPDX-License-Identifier: MIT
// The `plare` program: subcommand dispatch, --json summaries, progress bars, error handling.
// Exit codes (core/error.hpp): 0 ok, 1 a bad file or a failed operation, 2 bad usage, 3 an
// internal error. With --json a failure's last line on stdout is
// {"error": message, "kind": ..., "exit_code": ..., "file": ..., "field": ..., "option": ...}.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <new>
#include <plare/config.hpp>
#include <plare/core/error.hpp>
#include <plare/io/durable.hpp>

#include "cli.hpp"
#include "guards.hpp"

namespace plare_cli {

global_options& options() {
  static global_options o;
  return o;
}

void say(const std::string& line) {
  if (options().json)
    std::cerr << line << '\n';
  else
    std::cout << line << '\n';
}

void warn(const std::string& line) {
  if (isatty(fileno(stderr)) != 0) std::cerr << "\r\033[K";  // over a progress bar's line
  std::cerr << "plare: warning: " << line << std::endl;
}

progress::progress(std::string label, long long total)
    : label_(std::move(label)),
      total_(total),
      enabled_(!options().quiet && isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

progress::~progress() { finish(); }

void progress::update(long long done, const std::string& status) {
  done_ = done;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : 0.0;
  const int width = 28;
  const int filled =
      total_ > 0 ? static_cast<int>(width * std::min<long long>(done, total_) / total_) : 0;
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %lld/%lld %.1f/s ETA %.0fs %s\033[K", label_.c_str(), bar.c_str(),
               done, total_, rate, eta, status.c_str());
  std::fflush(stderr);
}

void progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) {
    update(done_);
    std::fputc('\n', stderr);
  }
}

/// CLI11 would wrap "--seed -1" to 2^64 - 1. One check for every subcommand's options.
void check_numeric_options(const CLI::App& sub) {
  for (const CLI::Option* opt : sub.get_options()) {
    const std::string type = opt->get_type_name();
    for (const std::string& v : opt->results()) {
      const std::string name = opt->get_name();
      if (type == "FLOAT" || type.rfind("FLOAT", 0) == 0) {
        char* end = nullptr;
        errno = 0;
        const double d = std::strtod(v.c_str(), &end);
        if (end != v.c_str() && !std::isfinite(d))
          throw plare::usage_error(name, "must be a finite number, not '" + v + "'");
      } else if (type.rfind("UINT", 0) == 0) {
        const auto first = v.find_first_not_of(" \t");
        if (first != std::string::npos && v[first] == '-')
          throw plare::usage_error(
              name, "must be a non-negative integer (0 to 2^64 - 1), not '" + v + "'");
      }
    }
  }
}

// PLARE_CLI_NO_MAIN: the program's sources built into another executable that has its own
// main (the YAML fuzz target, tests/fuzz/CMakeLists.txt); what only main uses goes with it
#ifndef PLARE_CLI_NO_MAIN
namespace {

/// The --json failure line.
std::string error_json(const std::string& message, plare::error_kind kind, const std::string& file,
                       const std::string& field, const std::string& option) {
  const char* kinds[] = {"failure", "usage", "data", "internal"};
  nlohmann::json j = {{"error", message},
                      {"kind", kinds[static_cast<int>(kind)]},
                      {"exit_code", plare::exit_code(kind)},
                      {"file", file.empty() ? nlohmann::json(nullptr) : nlohmann::json(file)},
                      {"field", field.empty() ? nlohmann::json(nullptr) : nlohmann::json(field)}};
  if (!option.empty()) j["option"] = option;
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

bool json_requested(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--json") return true;
  return plare_cli::options().json;
}

}  // namespace
#endif  // PLARE_CLI_NO_MAIN

}  // namespace plare_cli

#ifndef PLARE_CLI_NO_MAIN
int main(int argc, char** argv) {
  // a write past `ulimit -f` then fails with EFBIG and a message, instead of killing us
  std::signal(SIGXFSZ, SIG_IGN);
  plare::io::on_recovery([](const std::string& line) { plare_cli::say(line); });
  using namespace plare_cli;
  CLI::App app{"plare " PLARE_VERSION_STRING
               ": policy learning from VLM preference feedback without reward modelling"};
  app.require_subcommand(1);
  app.set_version_flag("--version", PLARE_VERSION_STRING);
  auto& cmds = registry();
  std::sort(cmds.begin(), cmds.end(),
            [](const command& a, const command& b) { return a.name < b.name; });
  std::function<summary()> run;
  try {
    // declaring options can fail too: a registered part whose option clashes is an internal error
    for (auto& c : cmds) {
      CLI::App* sub = app.add_subcommand(c.name, c.help);
      sub->add_flag("--json", options().json,
                    "print a one-line JSON summary as the last line of output");
      sub->add_flag("--quiet", options().quiet, "no progress bar");
      auto runner = c.setup(*sub);
      sub->callback([&run, runner] { run = runner; });
    }
  } catch (const plare::error& e) {
    std::cerr << e.what() << '\n';
    return plare::exit_code(e.kind());
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "plare: " << e.what() << "\n(run 'plare --help' or 'plare <command> --help')\n";
    if (json_requested(argc, argv))
      std::cout << error_json(std::string("plare: ") + e.what(), plare::error_kind::usage, "", "",
                              "")
                << std::endl;
    return 2;
  }
  const bool json = json_requested(argc, argv);
  auto fail = [json](const std::string& what, plare::error_kind kind, const std::string& file = {},
                     const std::string& field = {}, const std::string& option = {}) {
    std::cerr << what << '\n';
    if (json) std::cout << error_json(what, kind, file, field, option) << std::endl;
    return plare::exit_code(kind);
  };
  try {
    for (const CLI::App* sub : app.get_subcommands()) check_numeric_options(*sub);
    summary s = run();
    if (options().json) std::cout << s.dump() << std::endl;
    return 0;
  } catch (const plare::io::write_error&
               e) {  // named as the user knows it: the option, the output's path
    const auto [r, option] = output_error(e);
    return fail(r.what(), r.kind(), r.file(), r.field(), option);
  } catch (const plare::data_error& e) {
    return fail(e.what(), e.kind(), e.file(), e.field());
  } catch (const plare::usage_error& e) {
    return fail(e.what(), e.kind(), "", "", e.option());
  } catch (const plare::error& e) {
    return fail(e.what(), e.kind());
  } catch (const std::bad_alloc&) {
    return fail("plare: out of memory (a size option too large for this machine?)",
                plare::error_kind::failure);
  } catch (const std::filesystem::filesystem_error& e) {
    return fail(std::string("plare: ") + e.what(), plare::error_kind::failure, e.path1().string());
  } catch (const std::exception& e) {  // not plare's (the standard library's, a dependency's)
    return fail(std::string("plare: ") + e.what(), plare::error_kind::failure);
  }
}
#endif  // PLARE_CLI_NO_MAIN

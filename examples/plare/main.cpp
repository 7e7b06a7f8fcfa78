// SPDX-License-Identifier: MIT
// The `plare` program: subcommand dispatch, --json summaries, progress bars, error handling.
// Exit codes: 0 ok, 1 runtime failure (a bad file, a failed run), 2 bad usage.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <plare/config.hpp>
#include <plare/core/error.hpp>

#include "cli.hpp"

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
    : label_(std::move(label)), total_(total),
      enabled_(!options().quiet && isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()), last_(start_) {}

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
  const int filled = total_ > 0 ? static_cast<int>(width * std::min<long long>(done, total_) / total_) : 0;
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %lld/%lld %.1f/s ETA %.0fs %s\033[K", label_.c_str(), bar.c_str(), done,
               total_, rate, eta, status.c_str());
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

}  // namespace plare_cli

int main(int argc, char** argv) {
  using namespace plare_cli;
  CLI::App app{"plare " PLARE_VERSION_STRING
               ": policy learning from VLM preference feedback without reward modelling"};
  app.require_subcommand(1);
  app.set_version_flag("--version", PLARE_VERSION_STRING);
  auto& cmds = registry();
  std::sort(cmds.begin(), cmds.end(), [](const command& a, const command& b) { return a.name < b.name; });
  std::function<summary()> run;
  for (auto& c : cmds) {
    CLI::App* sub = app.add_subcommand(c.name, c.help);
    sub->add_flag("--json", options().json, "print a one-line JSON summary as the last line of output");
    sub->add_flag("--quiet", options().quiet, "no progress bar");
    auto runner = c.setup(*sub);
    sub->callback([&run, runner] { run = runner; });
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
    return 2;
  }
  try {
    summary s = run();
    if (options().json) std::cout << s.dump() << std::endl;
    return 0;
  } catch (const plare::error& e) {
    std::cerr << e.what() << '\n';
    return plare::exit_code(e.kind());
  } catch (const std::exception& e) {
    std::cerr << e.what() << '\n';
    return 1;
  }
}

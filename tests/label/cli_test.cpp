// SPDX-License-Identifier: MIT
// `plare label` as a user runs it: a run with simulated VLM latency and failures, a resume
// that asks nothing, --retry-failed, a refused change of settings, a kill -9 and a resume.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/io/label_store.hpp>
#include <sstream>
#include <thread>

#include "label_test_util.hpp"

namespace {

struct outcome {
  int status = -1;  ///< exit code, or -signal
  std::string out, err;
  nlohmann::json json() const {
    const auto nl = out.find_last_of('\n', out.size() - 2);
    return nlohmann::json::parse(out.substr(nl == std::string::npos ? 0 : nl + 1));
  }
};

/// Runs plare with `args`; sends `sig` after `kill_after_ms` if > 0. With `store`, the clock
/// starts only once that label store holds its first answer (it has grown past the size it had
/// when first seen), so a slow start on a loaded machine cannot make the kill land before the
/// run has begun.
outcome run_plare(const std::filesystem::path& dir, std::vector<std::string> args,
                  int kill_after_ms = 0, int sig = SIGKILL, const std::string& store = {}) {
  args.insert(args.begin(), PLARE_CLI);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto out = dir / "stdout.txt", err = dir / "stderr.txt";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::dup2(::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), 1);
    ::dup2(::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), 2);
    if (::chdir(dir.c_str()) != 0) ::_exit(126);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int st = 0;
  bool exited = false;
  if (kill_after_ms > 0 && !store.empty()) {
    const auto file = dir / store;
    std::uintmax_t first_seen = 0;
    bool seen = false;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (std::chrono::steady_clock::now() < give_up) {
      if (::waitpid(pid, &st, WNOHANG) == pid) {
        exited = true;
        break;
      }
      std::error_code ec;
      const auto size = std::filesystem::file_size(file, ec);
      if (!ec && !seen) {
        seen = true;
        first_seen = size;
      } else if (!ec && size > first_seen) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  if (kill_after_ms > 0 && !exited) {
    std::this_thread::sleep_for(std::chrono::milliseconds(kill_after_ms));
    ::kill(pid, sig);
  }
  if (!exited) ::waitpid(pid, &st, 0);
  outcome o;
  o.status = WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
  auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  o.out = slurp(out);
  o.err = slurp(err);
  return o;
}

}  // namespace

TEST_CASE("plare label: resume, retry failures, refuse other settings, survive kill -9") {
  plare_test::temp_dir dir("cli");
  REQUIRE(run_plare(dir.path, {"generate", "--task", "point-mass", "--episodes", "30", "--seed",
                               "1", "--out", "ds", "--quiet"})
              .status == 0);
  const std::vector<std::string> label = {"label",  "--dataset",
                                          "ds",     "--pairs",
                                          "200",    "--segment-length",
                                          "16",     "--teacher",
                                          "noisy",  "--flip",
                                          "0.1",    "--seed",
                                          "4",      "--out",
                                          "prefs",  "--simulate-latency",
                                          "0.02",   "--simulate-failures",
                                          "0.2",    "--max-in-flight",
                                          "8",      "--json",
                                          "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    auto a = label;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };

  // killed part-way, then resumed
  const auto killed = run_plare(dir.path, label, 60, SIGKILL, "prefs.labels");
  CHECK(killed.status == -SIGKILL);
  const auto partial = plare::io::read_label_store(dir.path / "prefs.labels").records.size();
  CHECK(partial > 0);
  CHECK(partial < 200);

  const auto first = run_plare(dir.path, label);
  REQUIRE_MESSAGE(first.status == 0, first.err);
  const auto j1 = first.json();
  CHECK(j1["resumed_labels"].get<int>() + j1["resumed_failures"].get<int>() ==
        static_cast<int>(partial));
  CHECK(j1["asked"].get<int>() == 200 - static_cast<int>(partial));
  CHECK(j1["labels"].get<int>() + j1["failures"].get<int>() == 200);
  CHECK(j1["failures"].get<int>() > 0);  // 20% simulated failures
  CHECK(j1["agreement_with_return"].get<double>() > 0.8);
  CHECK(j1["first"].get<int>() + j1["second"].get<int>() + j1["equal"].get<int>() ==
        j1["labels"].get<int>());
  CHECK(plare::io::load_preferences(dir.path / "prefs").size() == j1["labels"].get<int>());

  // the same command again asks nothing
  const auto again = run_plare(dir.path, label);
  REQUIRE(again.status == 0);
  CHECK(again.json()["asked"] == 0);
  CHECK(again.json()["labels"] == j1["labels"]);

  // --retry-failed asks exactly the failed pairs once
  const auto retry = run_plare(dir.path, with({"--retry-failed"}));
  REQUIRE(retry.status == 0);
  const auto j3 = retry.json();
  CHECK(j3["asked"] == j1["failures"]);
  CHECK(j3["retried"] == j1["failures"]);
  CHECK(j3["labels"].get<int>() == j1["labels"].get<int>() + j3["retried_ok"].get<int>());
  CHECK(plare::io::load_preferences(dir.path / "prefs").size() == j3["labels"].get<int>());

  // Ctrl-C stops asking, records what was in flight, exits 1; the same command then finishes
  auto longer = label;
  longer[std::find(longer.begin(), longer.end(), "--out") - longer.begin() + 1] = "prefs_int";
  const auto interrupted = run_plare(dir.path, longer, 60, SIGINT, "prefs_int.labels");
  CHECK(interrupted.status == 1);
  CHECK(interrupted.err.find("interrupted; every answer so far is in prefs_int.labels") !=
        std::string::npos);
  const auto stopped_at = plare::io::read_label_store(dir.path / "prefs_int.labels").records.size();
  CHECK(stopped_at > 0);
  CHECK(stopped_at < 200);
  const auto finished = run_plare(dir.path, longer);
  REQUIRE(finished.status == 0);
  CHECK(finished.json()["asked"].get<std::size_t>() == 200 - stopped_at);

  // another seed (or another noise setting) on the same store is refused, naming the setting
  auto other = label;
  other[std::find(other.begin(), other.end(), "--seed") - other.begin() + 1] = "5";
  const auto refused = run_plare(dir.path, other);
  CHECK(refused.status == 2);
  CHECK(refused.err.find("seed: 4 in the store, 5 now") != std::string::npos);
  auto noisier = label;
  noisier[std::find(noisier.begin(), noisier.end(), "--flip") - noisier.begin() + 1] = "0.3";
  const auto refused2 = run_plare(dir.path, noisier);
  CHECK(refused2.status == 2);
  CHECK(refused2.err.find("flip: 0.1 in the store, 0.3 now") != std::string::npos);
  // a store path of one's own choosing starts afresh
  other.insert(other.end(), {"--store", "other.labels"});
  const auto fresh = run_plare(dir.path, other);
  CHECK(fresh.status == 0);
  CHECK(fresh.json()["asked"] == 200);
}

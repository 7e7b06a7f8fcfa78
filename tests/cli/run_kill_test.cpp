// SPDX-License-Identifier: MIT
// `plare run` killed with SIGKILL inside each of its stages (generate, label, train, and the
// report, which has a stage record of its own for this), again and again, then resumed: the run
// folder ends with the same report, byte for byte, as a run that was never interrupted (issue 20).
// Labelled `slow`: .ci/slow.sh runs it. PLARE_KILL_SEED replays another kill schedule.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <plare/core/rng.hpp>
#include <thread>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {

std::uint64_t kill_seed() {
  const char* s = std::getenv("PLARE_KILL_SEED");
  return s ? std::strtoull(s, nullptr, 10) : 20261217;
}

/// Slow enough stages to be killed inside: 30 episodes, labels answered one at a time after
/// 3 ms each (a stand-in VLM), a checkpoint every update of 120.
const char* config = R"(task: drawer-open
seed: 3
seeds: [1]
dataset:
  episodes: 30
labels:
  pairs: 60
  segment_length: 16
  simulate_latency: 0.003
  max_in_flight: 1
teacher:
  name: noisy
  accuracy: 0.7
  equal_rate: 0.1
network:
  hidden: [16, 16]
schedule:
  steps: 120
  lr: 1.0e-3
trainer:
  batch: 4
  eval_every: 40
  eval_episodes: 1
  log_every: 10
  checkpoint_every: 1
methods:
  - name: plare
    schedule: {bc_steps: 40, warmup: 10}
  - name: bc
    alg: bc
report:
  window: 2
)";

/// Stage `id`'s record: 0 none, 1 started and not finished, 2 finished.
int stage_state(const fs::path& out, const std::string& id) {
  try {
    std::ifstream in(out / "stages" / (id + ".json"));
    if (!in) return 0;
    return nlohmann::json::parse(in).at("done").get<bool>() ? 2 : 1;
  } catch (const std::exception&) {
    return 0;  // being replaced (atomically): read again
  }
}

/// Starts the run, waits until stage `id` is under way and kills it a random 0-`within_us`
/// later. True if the kill landed while the stage was still under way.
bool kill_in_stage(const std::string& args, const fs::path& out, const std::string& id,
                   plare::rng& g, double within_us) {
  const pid_t pid = spawn_plare(args);
  int state = 0;
  for (int i = 0; i < 600000 && (state = stage_state(out, id)) == 0; ++i) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0), "a run failed: " << args);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  if (state == 1)
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(plare::uniform(g, 0.0, within_us))));
  const bool inside = stage_state(out, id) == 1;  // before the kill: still under way
  ::kill(pid, SIGKILL);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) return inside;
  REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0), "a run failed: " << args);
  return false;
}

}  // namespace

TEST_CASE("kill -9 in each stage of plare run: resumed, the same report as an unbroken run") {
  temp_dir d;
  const fs::path cfg = d.path / "kill.yaml";
  std::ofstream(cfg) << config;
  const fs::path out = d.path / "killed", ref = d.path / "unbroken";
  const std::string args = "run " + cfg.string() + " --out " + out.string() + " --quiet";
  plare::rng g(kill_seed());
  MESSAGE("kill schedule seed " << kill_seed() << " (PLARE_KILL_SEED replays another)");
  struct target {
    const char* stage;
    double within_us;
  };
  // up to three kills in each stage while it is under way, at random moments within its first
  // fraction of a second; each stage must have been killed at least once
  const target targets[] = {{"generate", 300000},
                            {"label-teacher", 50000},
                            {"train-plare-seed1", 500000},
                            {"train-bc-seed1", 500000}};
  int kills = 0;
  for (const auto& t : targets) {
    const std::string stage = t.stage;
    CAPTURE(stage);
    int here = 0;
    for (int k = 0; k < 6 && here < 3 && stage_state(out, t.stage) != 2; ++k)
      if (kill_in_stage(args, out, t.stage, g, t.within_us)) ++here;
    CHECK(here >= 1);
    kills += here;
  }
  // the report: it runs again on every resume, so each try starts with its record and its
  // files removed, and a kill inside it must leave report.json and .md whole or absent
  std::vector<std::string> reports_seen;
  {
    CAPTURE("report");
    int here = 0;
    for (int k = 0; k < 40 && here < 3; ++k) {
      for (const char* f : {"stages/report.json", "report.json", "report.md"}) fs::remove(out / f);
      if (!kill_in_stage(args, out, "report", g, 20000)) continue;
      ++here;
      if (fs::exists(out / "report.json"))
        reports_seen.push_back(slurp_binary(out / "report.json"));
    }
    CHECK(here >= 1);
    kills += here;
    MESSAGE(here << " kills inside the report, " << reports_seen.size() << " left a report.json");
  }
  MESSAGE(kills << " kills landed inside their stage");
  const auto finish = run(args + " --json");
  REQUIRE_MESSAGE(finish.code == 0, finish.err);
  const auto unbroken = run("run " + cfg.string() + " --out " + ref.string() + " --quiet");
  REQUIRE_MESSAGE(unbroken.code == 0, unbroken.err);
  CHECK(slurp_binary(out / "report.json") == slurp_binary(ref / "report.json"));
  CHECK(slurp_binary(out / "report.md") == slurp_binary(ref / "report.md"));
  for (const auto& r : reports_seen) CHECK(r == slurp_binary(ref / "report.json"));
  CHECK(stage_state(out, "report") == 2);
  for (const char* f : {"train/plare/seed1/evaluations.jsonl", "train/plare/seed1/evaluations.csv",
                        "train/bc/seed1/evaluations.csv", "labels/teacher/labels.npy"}) {
    CAPTURE(f);
    CHECK(slurp_binary(out / f) == slurp_binary(ref / f));
  }
  // the training weights too (bit for bit, as plare train's own kill loop checks)
  CHECK(slurp_binary(out / "train/plare/seed1/checkpoint/parameters.npy") ==
        slurp_binary(ref / "train/plare/seed1/checkpoint/parameters.npy"));
}

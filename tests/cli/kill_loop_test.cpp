// SPDX-License-Identifier: MIT
// kill -9 at random moments of the program's writers, again and again (issue 15):
// - `plare train --checkpoint-every 1`: resumed after every kill, the step count never goes
//   back, and the final weights and Adam moments equal an unbroken run's bit for bit;
// - `plare train --algo rlvlmf` likewise, with a fixed --steps (IQL's cosine schedule);
// - `plare generate --force` and `plare label`'s final write onto an existing artifact: after
//   every kill the artifact loads (verified) and is the old version or the new one, never a mix.
// Labelled `slow` (tens of seconds): `.ci/slow.sh` runs it. PLARE_KILL_SEED replays a schedule.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <plare/core/rng.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/io/checkpoint.hpp>
#include <thread>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {

constexpr int kills_wanted = 30;

std::uint64_t kill_seed() {
  const char* s = std::getenv("PLARE_KILL_SEED");
  return s ? std::strtoull(s, nullptr, 10) : 20261215;
}

/// The step of the checkpoint in `ckpt`, -1 if none (read without recovering: a writer may run).
long long checkpoint_step(const fs::path& ckpt) {
  try {
    std::ifstream in(ckpt / "manifest.json");
    if (!in) return -1;
    return nlohmann::json::parse(in).at("step").get<long long>();
  } catch (const std::exception&) {
    return -1;
  }
}

/// Runs `args` and SIGKILLs it at a random moment: half the time within `startup_us` of the
/// start (loading, recovery, the first commit), half the time a random 0-40 ms after the
/// checkpoint in `ckpt` has moved past `after` (inside the checkpoint writes of a running
/// training). True if the kill landed.
bool run_and_kill_training(const std::string& args, plare::rng& g, const fs::path& ckpt,
                           long long after, double startup_us) {
  const pid_t pid = spawn_plare(args);
  if (plare::bernoulli(g, 0.5)) {
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(plare::uniform(g, 0.0, startup_us))));
  } else {
    for (int i = 0; i < 20000 && checkpoint_step(ckpt) <= after; ++i)
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(plare::uniform(g, 0.0, 40000.0))));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

std::size_t stage_dirs(const fs::path& dir);

/// Runs `args` and SIGKILLs it: half the time at a random moment within `startup_us`, half the
/// time a random 0-`commit_us` after a staging directory appears beside the output in `parent`
/// (inside the commit). True if the kill landed.
bool run_and_kill_commit(const std::string& args, plare::rng& g, const fs::path& parent,
                         double startup_us, double commit_us) {
  const pid_t pid = spawn_plare(args);
  if (plare::bernoulli(g, 0.5)) {
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(plare::uniform(g, 0.0, startup_us))));
  } else {
    for (int i = 0; i < 40000 && stage_dirs(parent) == 0; ++i) {
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) {  // finished before we saw its stage
        REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0),
                        "a run that was not killed failed: " << args);
        return false;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(250));
    }
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(plare::uniform(g, 0.0, commit_us))));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) return true;
  REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0),
                  "a run that was not killed failed: " << args);
  return false;
}

std::size_t stage_dirs(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".plare-stage-") != std::string::npos) ++n;
  return n;
}

/// After kill number `kills`: the checkpoint in `ckpt`, if any, recovered and verified, is not
/// behind `last_step`, which moves to its step.
void check_step_advanced(const fs::path& ckpt, int kills, long long& last_step) {
  if (!fs::exists(ckpt)) return;
  const auto m = plare::io::read_checkpoint_manifest(ckpt);  // recovers, verifies the format
  const auto step = m["step"].get<long long>();
  CHECK_MESSAGE(step >= last_step, "kill " << kills << ": the checkpoint went back from step "
                                           << last_step << " to " << step);
  last_step = step;
}

/// The training loops' inputs: a 20-episode point-mass dataset and 80 oracle labels on it.
void make_training_inputs(const std::string& data, const std::string& labels) {
  REQUIRE(
      run("generate --task point-mass --episodes 20 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 80 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
}

}  // namespace

TEST_CASE(
    "kill -9 loop: plare train --checkpoint-every 1 resumes to the unbroken run's weights and "
    "evaluations, bit for bit") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string();
  make_training_inputs(data, labels);
  const std::string common =
      "train --dataset " + data + " --labels " + labels +
      " --algo cpl --hidden 16,16 --dropout 0.1 --bc-steps 10 --warmup 10 --batch 8 --lr 1e-3 "
      "--seed 3 --eval-every 4 --eval-episodes 3 --checkpoint-every 1 --log-every 3 --quiet";
  const fs::path out = d.path / "run", ckpt = out / "checkpoint";
  plare::rng g(kill_seed());
  MESSAGE("kill schedule seed " << kill_seed() << " (PLARE_KILL_SEED replays another)");
  // many steps, so the killed runs never finish; the run then ends at the step it reached + 25
  const std::string endless = common + " --steps 100000000 --out " + out.string();
  int kills = 0, attempts = 0;
  long long last_step = 0;
  while (kills < kills_wanted && attempts < 3 * kills_wanted) {
    ++attempts;
    if (run_and_kill_training(endless, g, ckpt, last_step, 400000.0)) ++kills;
    check_step_advanced(ckpt, kills, last_step);
  }
  CHECK(kills >= kills_wanted);
  const long long final_steps = last_step + 25;
  const auto finish = run(common + " --steps " + std::to_string(final_steps) + " --out " +
                          out.string() + " --json");
  REQUIRE(finish.code == 0);
  CHECK(last_json_line(finish.out)["resumed_from"] == last_step);
  const auto ref = run(common + " --steps " + std::to_string(final_steps) + " --out " +
                       (d.path / "ref").string());
  REQUIRE(ref.code == 0);
  for (const char* f : {"parameters.npy", "adam_m.npy", "adam_v.npy"}) {
    CAPTURE(f);
    CHECK(slurp_binary(ckpt / f) == slurp_binary(d.path / "ref" / "checkpoint" / f));
  }
  // every evaluation point, none lost to a kill that landed between a checkpoint and the point
  // of the same step (the CI failure of 7f2f49d: the saver ran before the evaluation)
  // and every training-log line: a kill inside a 3-update window resumes with that window's
  // sums from the checkpoint (a run resumed mid-window logged the mean of the updates since the
  // resume only: the report's last loss differed, found by run_kill_test's seed 12)
  for (const char* f : {"evaluations.jsonl", "evaluations.csv", "train_log.jsonl"}) {
    CAPTURE(f);
    CHECK(slurp_binary(out / f) == slurp_binary(d.path / "ref" / f));
  }
  CHECK(stage_dirs(out) == 0);
  CHECK(plare::io::stale_temporaries(out).empty());  // no run.json.plare-tmp-* a kill left
  MESSAGE("train: " << kills << " kills in " << attempts << " runs, reached step " << last_step
                    << " before finishing");
}

TEST_CASE(
    "kill -9 loop: plare train --algo rlvlmf (reward model, then IQL) resumes to the unbroken "
    "run's networks, bit for bit") {
  // RL-VLM-F's checkpoint holds every network (policy, reward model, value, twin Q and their
  // targets) with their Adam moments and both samplers' positions; IQL's cosine schedule fixes
  // --steps, so every rerun is the same command, killed until one finishes.
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string();
  make_training_inputs(data, labels);
  constexpr long long steps = 100, reward_steps = 30;
  const std::string common =
      "train --dataset " + data + " --labels " + labels +
      " --algo rlvlmf --hidden 16,16 --reward-hidden 16,16 --critic-hidden 16,16 --batch 8 "
      "--iql-batch 32 --steps " +
      std::to_string(steps) + " --reward-steps " + std::to_string(reward_steps) +
      " --seed 3 --eval-episodes 0 --checkpoint-every 1 --quiet --out ";
  const fs::path out = d.path / "run", ckpt = out / "checkpoint";
  plare::rng g(kill_seed() + 3);
  MESSAGE("kill schedule seed " << kill_seed() + 3 << " (PLARE_KILL_SEED replays another)");
  int kills = 0, attempts = 0, in_reward = 0, in_iql = 0;
  long long last_step = 0;
  // a kill after the checkpoint passed a step 0-8 ahead, so 24 kills reach both phases
  while (last_step < steps && kills < 24 && attempts < 100) {
    ++attempts;
    const long long before = last_step;
    const auto ahead = static_cast<long long>(plare::uniform(g, 0.0, 9.0));
    if (run_and_kill_training(common + out.string(), g, ckpt, last_step + ahead, 300000.0)) {
      ++kills;
      (before < reward_steps ? in_reward : in_iql) += 1;
    }
    check_step_advanced(ckpt, kills, last_step);
  }
  // a run the kill missed may have finished; otherwise this one finishes the training
  const auto finish = run(common + out.string() + " --json");
  REQUIRE(finish.code == 0);
  CHECK(kills >= 8);
  CHECK(in_reward >= 1);  // kills landed in both phases
  CHECK(in_iql >= 1);
  const auto ref = run(common + (d.path / "ref").string());
  REQUIRE(ref.code == 0);
  int compared = 0;
  for (const auto& e : fs::directory_iterator(d.path / "ref" / "checkpoint")) {
    if (e.path().extension() != ".npy") continue;
    const auto f = e.path().filename();
    CAPTURE(f.string());
    CHECK(slurp_binary(ckpt / f) == slurp_binary(e.path()));
    ++compared;
  }
  CHECK(compared >= 7);  // policy, reward model, value, q1, q2 and their Adam states at least
  CHECK(stage_dirs(out) == 0);
  CHECK(plare::io::stale_temporaries(out).empty());
  MESSAGE("rlvlmf: " << kills << " kills (" << in_reward << " in the reward phase, " << in_iql
                     << " in IQL) in " << attempts << " runs, " << compared
                     << " checkpoint arrays compared");
}

/// The bytes of every file a verified dataset's manifest lists (the manifest itself aside: its
/// generation differs between otherwise equal versions). Loading first recovers an interrupted
/// write and verifies sizes and CRC-32Cs, so this is the version a consumer would read.
std::map<std::string, std::string> dataset_files(const fs::path& dir) {
  plare::io::artifact_info info;
  (void)plare::io::load_dataset<float>(dir, &info);
  std::map<std::string, std::string> out;
  for (const auto& [name, e] : info.manifest.at("files").items())
    out[name] = slurp_binary(dir / name);
  return out;
}

/// What a kill left beside `out` before recovery: the staging directories and how many of them
/// hold a whole version (a manifest.json).
struct left_behind {
  int stages = 0, with_manifest = 0;
};
left_behind inspect(const fs::path& parent) {
  left_behind l;
  for (const auto& e : fs::directory_iterator(parent)) {
    if (e.path().filename().string().find(".plare-stage-") == std::string::npos) continue;
    ++l.stages;
    l.with_manifest += fs::exists(e.path() / "manifest.json");
  }
  return l;
}

// Every file is compared, not only the observations: a mix of two versions' files would show.
// (The skipped version of this case kept `load_dataset(...).observations()`, an Eigen::Map into
// a dataset destroyed at the end of that statement, and compared freed memory: it found
// "neither version" or crashed whatever the commit did.)
TEST_CASE(
    "kill -9 loop: plare generate --force onto a dataset leaves the old one or the new one, never "
    "a mix") {
  temp_dir d;
  const fs::path out = d.path / "data";
  auto args = [&](int seed) {
    return "generate --task point-mass --episodes 300 --noise 0.3 --seed " + std::to_string(seed) +
           " --force --quiet --out " + out.string();
  };
  REQUIRE(run(args(2)).code == 0);
  const auto second = dataset_files(out);
  REQUIRE(run(args(1)).code == 0);
  const auto first = dataset_files(out);
  // the seeds give different bytes in every array file, so a mix of files would show
  for (const char* f : {"observations.npy", "actions.npy", "states.npy", "rewards.npy"}) {
    CAPTURE(f);
    REQUIRE(first.count(f) == 1);
    REQUIRE(first.at(f) != second.at(f));
  }
  plare::rng g(kill_seed() + 1);
  int kills = 0, attempts = 0, saw_first = 0, saw_second = 0, left_stage = 0, left_whole = 0;
  while (kills < kills_wanted &&
         attempts < 8 * kills_wanted) {  // a fast machine finishes many runs first
    const int seed = 1 + attempts % 2;
    ++attempts;
    if (run_and_kill_commit(args(seed), g, d.path, 300000.0, 30000.0)) ++kills;
    const auto l = inspect(d.path);
    left_stage += l.stages > 0;
    left_whole += l.with_manifest > 0;
    const auto now = dataset_files(out);  // recovers, verifies every file
    const bool is_first = now == first, is_second = now == second;
    CHECK_MESSAGE((is_first || is_second),
                  "after kill " << kills << " (" << l.stages << " staging directories left, "
                                << l.with_manifest << " whole) the dataset is neither version");
    saw_first += is_first;
    saw_second += is_second;
    CHECK(stage_dirs(d.path) == 0);
  }
  CHECK(kills >= kills_wanted);
  MESSAGE("generate: " << kills << " kills in " << attempts << " runs; seed 1's version seen "
                       << saw_first << ", seed 2's " << saw_second
                       << "; kills that left a staging directory " << left_stage
                       << " (a whole version " << left_whole << ")");
}

TEST_CASE(
    "kill -9 loop: plare label's final write leaves the old preference dataset or the new one") {
  temp_dir d;
  const std::string data = (d.path / "data").string();
  const fs::path out = d.path / "labels";
  REQUIRE(
      run("generate --task point-mass --episodes 200 --seed 1 --out " + data + " --quiet").code ==
      0);
  auto args = [&](int pairs) {
    return "label --dataset " + data + " --pairs " + std::to_string(pairs) +
           " --segment-length 10 --teacher oracle --seed 1 --no-sync --quiet --out " + out.string();
  };
  // the store answers every pair from here on: the runs only rewrite the preference dataset
  REQUIRE(run(args(3000)).code == 0);
  const auto big = slurp_binary(out / "pairs.npy");
  REQUIRE(run(args(1500)).code == 0);
  const auto small = slurp_binary(out / "pairs.npy");
  plare::rng g(kill_seed() + 2);
  int kills = 0, attempts = 0;
  while (kills < kills_wanted &&
         attempts < 8 * kills_wanted) {  // a fast machine finishes many runs first
    const int pairs = attempts % 2 ? 1500 : 3000;
    ++attempts;
    if (run_and_kill_commit(args(pairs), g, d.path, 300000.0, 30000.0)) ++kills;
    const auto p = plare::io::load_preferences(out);  // recovers, verifies every file
    const auto now = slurp_binary(out / "pairs.npy");
    CHECK_MESSAGE((now == big || now == small),
                  "after kill " << kills << " pairs.npy is neither version");
    CHECK((p.size() == 3000 || p.size() == 1500));
    CHECK(stage_dirs(d.path) == 0);
  }
  CHECK(kills >= kills_wanted);
  MESSAGE("label: " << kills << " kills in " << attempts << " runs");
}

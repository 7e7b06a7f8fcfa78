// SPDX-License-Identifier: MIT
// The plare program as a user runs it: real processes, real files.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <algorithm>
#include <string>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

TEST_CASE("help and bad usage") {
  auto h = run("--help");
  CHECK(h.code == 0);
  CHECK(h.out.find("generate") != std::string::npos);
  CHECK(h.out.find("label") != std::string::npos);
  auto gh = run("generate --help");
  CHECK(gh.code == 0);
  CHECK(gh.out.find("--episodes") != std::string::npos);
  auto none = run("");
  CHECK(none.code == 2);
  auto missing = run("generate --task point-mass --seed 1");
  CHECK(missing.code == 2);
  CHECK(missing.err.find("--episodes is required") != std::string::npos);
  auto unknown = run("generate --task moon-landing --episodes 1 --seed 1 --out x");
  CHECK(unknown.code == 2);
  CHECK(unknown.err.find("unknown task 'moon-landing'") != std::string::npos);
  auto bad_file = run("info --dataset /nonexistent/dir");
  CHECK(bad_file.code == 1);
  CHECK(bad_file.err.find("/nonexistent/dir/manifest.json") != std::string::npos);
}

TEST_CASE("generate, info and label: --json summaries and bit-for-bit determinism") {
  temp_dir d;
  const std::string a = (d.path / "a").string(), b = (d.path / "b").string();
  auto ga = run("generate --task point-mass --episodes 30 --seed 4 --out " + a + " --json");
  REQUIRE(ga.code == 0);
  const auto j = last_json_line(ga.out);
  CHECK(j["episodes"] == 30);
  CHECK(j["steps"] == 30 * 50);
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 4 --out " + b).code == 0);
  for (const char* f : {"observations.npy", "actions.npy", "rewards.npy", "states.npy",
                        "success.npy", "episode_starts.npy", "manifest.json"}) {
    CAPTURE(f);
    CHECK(slurp_binary(fs::path(a) / f) == slurp_binary(fs::path(b) / f));
  }
  auto info = run("info --dataset " + a + " --json");
  REQUIRE(info.code == 0);
  CHECK(last_json_line(info.out)["observation_dim"] == 4);

  const std::string la = (d.path / "la").string(), lb = (d.path / "lb").string();
  const std::string label_args =
      " --pairs 300 --segment-length 20 --teacher noisy --temperature 1 --equal-threshold 0.1 "
      "--seed 3";
  auto l1 = run("label --dataset " + a + label_args + " --out " + la + " --json");
  REQUIRE(l1.code == 0);
  const auto lj = last_json_line(l1.out);
  CHECK(lj["labels"] == 300);
  CHECK(lj["first"].get<int>() + lj["second"].get<int>() + lj["equal"].get<int>() == 300);
  REQUIRE(run("label --dataset " + a + label_args + " --out " + lb).code == 0);
  for (const char* f : {"pairs.npy", "labels.npy", "annotations.jsonl", "manifest.json"}) {
    CAPTURE(f);
    CHECK(slurp_binary(fs::path(la) / f) == slurp_binary(fs::path(lb) / f));
  }
  // lb's label store was made with seed 3: another seed there is refused, a new output is fine
  auto refused =
      run("label --dataset " + a +
          " --pairs 300 --segment-length 20 --teacher noisy --temperature 1 --seed 4 --out " + lb);
  CHECK(refused.code == 2);
  CHECK(refused.err.find("seed: 3 in the store, 4 now") != std::string::npos);
  const std::string lc = (d.path / "lc").string();
  auto other_seed =
      run("label --dataset " + a +
          " --pairs 300 --segment-length 20 --teacher noisy --temperature 1 --seed 4 --out " + lc);
  REQUIRE(other_seed.code == 0);
  CHECK(slurp_binary(fs::path(la) / "pairs.npy") != slurp_binary(fs::path(lc) / "pairs.npy"));
  auto too_long = run("label --dataset " + a + " --pairs 10 --seed 1 --out " + lb);
  CHECK(too_long.code == 2);
  CHECK(
      too_long.err.find("segments of 64 steps do not fit in any episode (longest has 50 steps)") !=
      std::string::npos);
}

TEST_CASE(
    "label --score advantage --value-rollouts: the value's rollouts in the store's settings, a "
    "resume with another count refused, and the option refused where no value is rolled out") {
  temp_dir d;
  const std::string ds = (d.path / "ds").string();
  REQUIRE(run("generate --task point-mass --episodes 20 --seed 2 --out " + ds).code == 0);
  const std::string base = "label --dataset " + ds +
                           " --pairs 60 --segment-length 12 --teacher oracle --score advantage "
                           "--seed 5";
  const std::string one = (d.path / "one").string(), five = (d.path / "five").string();
  REQUIRE(run(base + " --out " + one).code == 0);
  auto r = run(base + " --value-rollouts 4 --value-noise 0.5 --out " + five + " --json");
  REQUIRE(r.code == 0);
  std::ifstream mf(fs::path(five) / "manifest.json");
  const auto m = nlohmann::json::parse(mf);
  const auto& opts = m.at("settings").at("extra").at("teacher_options");
  CHECK(opts.at("value_rollouts") == 4);
  CHECK(opts.at("value_noise") == 0.5);
  CHECK(opts.at("score") == "advantage");
  std::ifstream mf1(fs::path(one) / "manifest.json");
  const auto m1 = nlohmann::json::parse(mf1);
  // one rollout a state, as every store made before the option: nothing recorded
  CHECK_FALSE(m1.at("settings").at("extra").at("teacher_options").contains("value_rollouts"));
  // the same seed draws the same pairs: only their valuation differs
  CHECK(slurp_binary(fs::path(one) / "pairs.npy") == slurp_binary(fs::path(five) / "pairs.npy"));
  CHECK(run(base + " --value-rollouts 4 --value-noise 0.5 --out " + five).code == 0);  // resumes
  auto other = run(base + " --value-rollouts 2 --value-noise 0.5 --out " + five);
  CHECK(other.code == 2);
  CHECK(other.err.find("value_rollouts") != std::string::npos);
  auto wrong = run("label --dataset " + ds +
                   " --pairs 10 --segment-length 12 --teacher oracle --score return "
                   "--value-rollouts 2 --seed 5 --out " +
                   (d.path / "ret").string());
  CHECK(wrong.code == 2);
  CHECK(wrong.err.find("value-rollouts") != std::string::npos);
  // the extra rollouts only where the expert's own fails: recorded, and a resume of the store
  // made with them everywhere refused (the values differ)
  const std::string fails = (d.path / "fails").string();
  REQUIRE(run(base + " --value-rollouts 4 --value-noise 0.5 --value-rollouts-at failures --out " +
              fails)
              .code == 0);
  std::ifstream mff(fs::path(fails) / "manifest.json");
  const auto mfails = nlohmann::json::parse(mff);
  CHECK(mfails.at("settings").at("extra").at("teacher_options").at("value_rollouts_at") ==
        "failures");
  CHECK_FALSE(opts.contains("value_rollouts_at"));  // every state: nothing recorded
  auto mixed = run(base +
                   " --value-rollouts 4 --value-noise 0.5 --value-rollouts-at failures "
                   "--out " +
                   five);
  CHECK(mixed.code == 2);
  CHECK(mixed.err.find("value_rollouts_at") != std::string::npos);
  auto no_extra = run(base + " --value-rollouts-at failures --out " + (d.path / "none").string());
  CHECK(no_extra.code == 2);
  CHECK(no_extra.err.find("value-rollouts-at") != std::string::npos);
}

// SPDX-License-Identifier: MIT
// `plare train --algo sft | iql | rlvlmf` (issue 19) as a user runs them: real processes, real
// files.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../cli/cli_test_util.hpp"

namespace fs = std::filesystem;

namespace {
using result = plare_cli_test::run_result;
const fs::path work = fs::path(PLARE_TEST_BINARY_DIR) / "cli_baselines_test";
using plare_cli_test::slurp_binary;
inline std::string slurp(const fs::path& p) { return slurp_binary(p); }
result plare(const std::string& args) { return plare_cli_test::run_in(work, args); }
nlohmann::json last_line(const std::string& out) { return plare_cli_test::last_json_line(out); }
const std::string common =
    "--dataset data --labels labels --hidden 32,32 --reward-hidden 32,32 --critic-hidden 32,32 "
    "--dropout 0.1 --batch 16 "
    "--iql-batch 64 --seed 3 --eval-episodes 5 --eval-every 0 --quiet";
}  // namespace

TEST_CASE(
    "plare train --algo rlvlmf / iql / sft: summaries, checkpoints with every network, resume byte "
    "for byte") {
  fs::remove_all(work);
  fs::create_directories(work);
  REQUIRE(plare("generate --task point-mass --episodes 40 --seed 1 --mix expert=0.5,biased=0.5 "
                "--out data --quiet")
              .code == 0);
  REQUIRE(plare("label --dataset data --pairs 200 --segment-length 16 --layout cpl --seed 2 "
                "--teacher oracle --score expert "
                "--out labels --quiet")
              .code == 0);

  const auto full =
      plare("train " + common + " --algo rlvlmf --steps 80 --reward-steps 30 --out rlvlmf --json");
  REQUIRE(full.code == 0);
  const auto s = last_line(full.out);
  CHECK(s["algo"] == "rlvlmf");
  CHECK(s["config"]["reward_steps"] == 30);
  CHECK(s["config"]["lr"] == 3e-4);    // IQL's rate unless --lr is given
  CHECK(s["filter"] == "soft-equal");  // PLARE's RL-VLM-F keeps equal labels as 0.5
  CHECK(s["iql"]["relabelled"] == true);
  CHECK(s["iql"]["transitions"].get<int>() > 0);
  CHECK(s["iql"]["reward_model"]["held_out_pairs"].get<int>() > 0);
  CHECK(s["iql"]["reward_model"]["held_out_accuracy"].get<double>() >= 0.0);
  CHECK(s["eval"]["episodes"] == 5);
  // the log names the phases: the reward model's, then IQL's
  bool reward = false, iql = false;
  for (const auto& r : s["log"]) {
    reward = reward || r["phase"] == "reward";
    iql = iql || (r["phase"] == "iql" && r["q_loss"].get<double>() > 0);
  }
  CHECK(reward);
  CHECK(iql);
  const auto m = nlohmann::json::parse(slurp(work / "rlvlmf/checkpoint/manifest.json"));
  for (const std::string n :
       {"policy", "reward_0", "value", "q1", "q2", "q1_target", "q2_target"}) {
    CAPTURE(n);
    CHECK(m["networks"].contains(n));
  }

  // stopped inside the reward phase and again inside IQL, resumed: the unbroken run's bytes
  REQUIRE(
      plare("train " + common + " --algo rlvlmf --steps 20 --reward-steps 30 --out part").code ==
      2);  // reward_steps > steps
  const std::string piece =
      "train " + common + " --algo rlvlmf --steps 80 --reward-steps 30 --out part2";
  REQUIRE(plare(piece + " --stop-at 20").code == 0);          // inside the reward phase
  const auto second = plare(piece + " --stop-at 50 --json");  // inside IQL
  REQUIRE(second.code == 0);
  CHECK(last_line(second.out)["resumed_from"] == 20);
  CHECK(last_line(second.out)["steps"] == 50);
  REQUIRE(plare(piece).code == 0);
  for (const std::string f :
       {"parameters.npy", "q1.npy", "value.npy", "reward_0.npy", "q2_target_adam_m.npy"}) {
    if (f == "q2_target_adam_m.npy") {
      CHECK_FALSE(fs::exists(work / "rlvlmf/checkpoint" / f));  // a target network has no optimizer
      continue;
    }
    CAPTURE(f);
    CHECK(slurp(work / "part2/checkpoint" / f) == slurp(work / "rlvlmf/checkpoint" / f));
  }

  const auto iql_full = plare("train " + common + " --algo iql --steps 60 --out iql --json");
  REQUIRE(iql_full.code == 0);
  CHECK(last_line(iql_full.out)["iql"]["relabelled"] == false);
  CHECK(last_line(iql_full.out)["config"]["reward_scale"] == 1.0);  // point-mass: its own scale
  CHECK(s["config"]["reward_scale"] == 1.0);                        // rlvlmf: the model's scale
  // the cosine schedule spans --steps: a run in pieces keeps it with --stop-at
  REQUIRE(plare("train " + common + " --algo iql --steps 60 --stop-at 25 --out iql_part").code ==
          0);
  const auto iql_resumed =
      plare("train " + common + " --algo iql --steps 60 --out iql_part --json");
  REQUIRE(iql_resumed.code == 0);
  CHECK(last_line(iql_resumed.out)["resumed_from"] == 25);
  for (const std::string f :
       {"parameters.npy", "adam_v.npy", "q1.npy", "q1_target.npy", "value_adam_m.npy"}) {
    CAPTURE(f);
    CHECK(slurp(work / "iql_part/checkpoint" / f) == slurp(work / "iql/checkpoint" / f));
  }
  // nor extended: the cosine schedule spans --steps
  const auto longer = plare("train " + common + " --algo iql --steps 90 --out iql");
  CHECK(longer.code == 2);
  CHECK(longer.err.find("another configuration") != std::string::npos);
  // an iql run folder is not resumed as another algorithm
  const auto clash =
      plare("train " + common + " --algo rlvlmf --steps 60 --reward-steps 10 --out iql");
  CHECK(clash.code == 2);
  CHECK(clash.err.find("--out") != std::string::npos);

  const auto sft =
      plare("train " + common + " --algo sft --steps 40 --bc-steps 20 --lr 1e-3 --out sft --json");
  REQUIRE(sft.code == 0);
  const auto j = last_line(sft.out);
  CHECK(j["algo"] == "sft");
  bool bc = false, pos = false;
  for (const auto& r : j["log"]) {
    bc = bc || r["phase"] == "bc";
    pos = pos || r["phase"] == "sft";
  }
  CHECK(bc);
  CHECK(pos);
  // IQL on similarity rewards (the progress test embedder)
  const auto sim = plare("train " + common +
                         " --algo iql --rewards similarity --clip 2 --steps 30 --out sim --json");
  REQUIRE(sim.code == 0);
  CHECK(last_line(sim.out)["config"]["rewards"] ==
        "similarity:point-mass-progress:clip2:the point is at the goal");
  CHECK(
      plare("train " + common + " --algo cpl --rewards similarity --steps 30 --out sim_cpl").code ==
      2);
  // the trained policies evaluate like any other
  const auto e = plare("eval --task point-mass --policy rlvlmf --episodes 5 --seed 4 --json");
  CHECK(e.code == 0);
}

TEST_CASE(
    "plare train --algo iql on a Sawyer task's rewards (MetaWorld's [0, 10]) scales them by 0.1 "
    "unless --reward-scale is given; rlvlmf keeps its reward model's scale") {
  const fs::path dir = work / "sawyer";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto in = [&](const std::string& a) { return plare_cli_test::run_in(dir, a); };
  REQUIRE(in("generate --task drawer-open --episodes 2 --seed 1 --out data --quiet").code == 0);
  REQUIRE(in("label --dataset data --pairs 20 --segment-length 16 --seed 2 --teacher oracle "
             "--score return --out labels --quiet")
              .code == 0);
  const std::string t =
      "train --dataset data --labels labels --hidden 8,8 --critic-hidden 8,8 --reward-hidden 8,8 "
      "--batch 4 --iql-batch 16 --steps 3 --eval-episodes 0 --quiet --json ";
  auto scale = [&](const std::string& a) {
    const auto r = in(t + a);
    REQUIRE(r.code == 0);
    return last_line(r.out)["config"]["reward_scale"].get<double>();
  };
  CHECK(scale("--algo iql --out iql") == 0.1);
  CHECK(scale("--algo iql --reward-scale 0.5 --out iql_half") == 0.5);
  CHECK(scale("--algo rlvlmf --reward-steps 1 --out rlvlmf") == 1.0);
  CHECK(in(t + "--algo iql --reward-scale 0 --out bad").code == 2);
}

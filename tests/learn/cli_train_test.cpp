// SPDX-License-Identifier: MIT
// `plare train` and `plare eval` as a user runs them: real processes, real files.
#include <doctest/doctest.h>

#include <cmath>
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
const fs::path work = fs::path(PLARE_TEST_BINARY_DIR) / "cli_train_test";
using plare_cli_test::slurp_binary;
inline std::string slurp(const fs::path& p) { return slurp_binary(p); }
result plare(const std::string& args) { return plare_cli_test::run_in(work, args); }
nlohmann::json last_line(const std::string& out) { return plare_cli_test::last_json_line(out); }
const std::string common =
    "--dataset data --labels labels --hidden 32,32 --dropout 0.1 --bc-steps 40 --warmup 20 --lr "
    "2e-3 --batch 16 "
    "--seed 3 --eval-episodes 10 --quiet";
}  // namespace

TEST_CASE("plare train / eval: CPL and BC on point-mass labels, resume, errors naming the flag") {
  fs::remove_all(work);
  fs::create_directories(work);
  REQUIRE(plare("generate --task point-mass --episodes 60 --seed 1 --mix expert=0.5,biased=0.5 "
                "--out data --quiet")
              .code == 0);
  REQUIRE(plare("label --dataset data --pairs 300 --segment-length 16 --layout cpl --seed 2 "
                "--teacher oracle --score expert "
                "--out labels --quiet")
              .code == 0);

  const auto cpl = plare("train " + common + " --algo cpl --steps 100 --out cpl --json");
  REQUIRE(cpl.code == 0);
  const auto s = last_line(cpl.out);
  CHECK(s["command"] == "train");
  CHECK(s["steps"] == 100);
  CHECK(s["pairs"] == 270);  // the default --val-fraction 0.1 holds out 30 labels
  CHECK(s["validation"]["held_out"] == 30);
  CHECK(s["resumed_from"].is_null());
  CHECK(s["eval"]["episodes"] == 10);
  CHECK(fs::exists(work / "cpl" / "checkpoint" / "manifest.json"));

  // stopped at 60 and resumed to 100 == the unbroken run, byte for byte
  REQUIRE(plare("train " + common + " --algo cpl --steps 60 --out part").code == 0);
  const auto resumed = plare("train " + common + " --algo cpl --steps 100 --out part --json");
  REQUIRE(resumed.code == 0);
  CHECK(last_line(resumed.out)["resumed_from"] == 60);
  CHECK(slurp(work / "part/checkpoint/parameters.npy") ==
        slurp(work / "cpl/checkpoint/parameters.npy"));
  CHECK(slurp(work / "part/checkpoint/adam_m.npy") == slurp(work / "cpl/checkpoint/adam_m.npy"));

  // another configuration in the same --out is refused
  const auto clash = plare("train " + common + " --algo cpl --steps 100 --bias 0.7 --out part");
  CHECK(clash.code == 2);
  CHECK(clash.err.find("--out") != std::string::npos);

  REQUIRE(plare("train " + common + " --algo bc --steps 100 --out bc").code == 0);
  for (const std::string p : {"expert", "random", "cpl", "bc/checkpoint"}) {
    CAPTURE(p);
    const auto e = plare("eval --task point-mass --policy " + p + " --episodes 10 --seed 4 --json");
    REQUIRE(e.code == 0);
    const auto j = last_line(e.out);
    CHECK(j["episodes"] == 10);
    if (p == "expert") CHECK(j["success_rate"] == 1.0);
    if (p == "random") CHECK(j["success_rate"] == 0.0);
  }

  struct bad {
    std::string args, flag;
  };
  for (const auto& b : {bad{"--bias 0", "--bias"}, bad{"--dropout -0.5", "--dropout"},
                        bad{"--hidden ''", "--hidden"}, bad{"--batch 301", "--batch"}}) {
    CAPTURE(b.args);
    const auto r =
        plare("train --dataset data --labels labels --algo cpl --steps 5 --bc-steps 0 --out bad " +
              b.args);
    CHECK(r.code == 2);
    CHECK(r.err.find("invalid " + b.flag) != std::string::npos);
  }
  // PLARE's default schedule (200k BC + 10k warm-up) does not fit 50 steps: refused, naming
  // --warmup and the numbers; --scale-schedule gives PLARE's proportions (20 BC, 1 warm-up)
  const auto unfinished =
      plare("train --dataset data --labels labels --algo cpl --steps 50 --batch 16 --out short");
  CHECK(unfinished.code == 2);
  CHECK(unfinished.err.find("invalid --warmup") != std::string::npos);
  CHECK(unfinished.err.find("210000") != std::string::npos);
  CHECK_FALSE(fs::exists(work / "short"));
  const auto scaled = plare(
      "train --dataset data --labels labels --algo cpl --steps 50 --batch 16 --hidden 8 "
      "--scale-schedule --eval-every 25 --eval-episodes 3 --seed 9 --out short --json --quiet");
  REQUIRE(scaled.code == 0);
  const auto sj = last_line(scaled.out);
  CHECK(sj["schedule"]["scaled"] == true);
  CHECK(sj["schedule"]["bc_steps"] == 20);
  CHECK(sj["schedule"]["warmup"] == 1);
  CHECK(sj["filter"] == "ignore-equal");
  CHECK(sj["config"]["batch"] == 16);
  CHECK(sj["build"]["threads"].get<int>() >= 1);
  CHECK(sj["steps_per_second"].get<double>() > 0);
  // evaluation points 0, 25, 50 draw their episodes from different seeds, the final one from step
  // 50's
  std::vector<std::uint64_t> seeds;
  {
    std::ifstream in(work / "short" / "evaluations.jsonl");
    for (std::string line; std::getline(in, line);)
      seeds.push_back(nlohmann::json::parse(line)["seed"].get<std::uint64_t>());
  }
  REQUIRE(seeds.size() == 3);
  CHECK(seeds[0] != seeds[1]);
  CHECK(seeds[1] != seeds[2]);
  CHECK(sj["eval"]["seed"].get<std::uint64_t>() == seeds[2]);
  const auto missing = plare("eval --task point-mass --policy no-such-policy");
  CHECK(missing.code == 2);
  CHECK(missing.err.find("--policy") != std::string::npos);
}

TEST_CASE(
    "plare train --precision bf16: recorded in the checkpoint, resumed in bf16, learns like fp32, "
    "and fp32 on a bf16 run's --out is another configuration") {
  const fs::path dir = work / "bf16";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto in = [&](const std::string& a) { return plare_cli_test::run_in(dir, a); };
  REQUIRE(in("generate --task point-mass --episodes 60 --seed 1 --mix expert=0.5,biased=0.5 "
             "--out data --quiet")
              .code == 0);
  REQUIRE(in("label --dataset data --pairs 300 --segment-length 16 --layout cpl --seed 2 "
             "--teacher oracle --score expert --out labels --quiet")
              .code == 0);
  const auto full =
      in("train " + common + " --algo cpl --steps 100 --precision bf16 --out b --json");
  REQUIRE(full.code == 0);
  const auto s = last_line(full.out);
  CHECK(s["config"]["precision"] == "bf16");
  CHECK(s["build"]["bf16"].get<std::string>().size() > 0);
  const auto manifest = nlohmann::json::parse(slurp(dir / "b/checkpoint/manifest.json"));
  CHECK(manifest["config"]["precision"] == "bf16");
  CHECK(manifest["precision"] == "float32");  // the stored parameters stay float
  // the same run in fp32 differs (the rounding is real) but learns the same task
  const auto f = in("train " + common + " --algo cpl --steps 100 --out f --json");
  REQUIRE(f.code == 0);
  CHECK(last_line(f.out)["config"]["precision"] == "fp32");
  CHECK(slurp(dir / "b/checkpoint/parameters.npy") != slurp(dir / "f/checkpoint/parameters.npy"));
  CHECK(std::abs(s["final_loss"].get<double>() - last_line(f.out)["final_loss"].get<double>()) <
        0.1);
  // stopped at 60 and resumed to 100 in bf16 == the unbroken bf16 run, byte for byte
  REQUIRE(in("train " + common + " --algo cpl --steps 60 --precision bf16 --out part").code == 0);
  const auto clash = in("train " + common + " --algo cpl --steps 100 --out part");
  CHECK(clash.code == 2);
  CHECK(clash.err.find("--out") != std::string::npos);
  const auto resumed =
      in("train " + common + " --algo cpl --steps 100 --precision bf16 --out part --json");
  REQUIRE(resumed.code == 0);
  CHECK(last_line(resumed.out)["resumed_from"] == 60);
  CHECK(slurp(dir / "part/checkpoint/parameters.npy") ==
        slurp(dir / "b/checkpoint/parameters.npy"));
  const auto bad = in("train " + common + " --algo cpl --steps 5 --precision fp16 --out bad");
  CHECK(bad.code == 2);
  CHECK(bad.err.find("--precision") != std::string::npos);
}

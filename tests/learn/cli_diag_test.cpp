// SPDX-License-Identifier: MIT
// `plare train` diagnostics (issue 25) as a user sees them: the training log, the saturation
// warning on noisy data, --alpha auto and its checkpoint, the held-out split. Real processes,
// real files; the data are constructed (actions with noise std 1.4, 64-step segments).
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <plare/io/dataset_io.hpp>
#include <string>

#include "learn_test_util.hpp"

#include "../cli/cli_test_util.hpp"

namespace fs = std::filesystem;

namespace {
using result = plare_cli_test::run_result;
const fs::path work = fs::path(PLARE_TEST_BINARY_DIR) / "cli_diag_test";
using plare_cli_test::slurp_binary;
inline std::string slurp(const fs::path& p) { return slurp_binary(p); }
result run_plare(const std::string& args) { return plare_cli_test::run_in(work, args); }
nlohmann::json last_line(const std::string& out) { return plare_cli_test::last_json_line(out); }
std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}
const std::string common =
    "train --dataset data --labels labels --algo cpl --hidden 32,32 --dropout 0.1 --batch 16 "
    "--bc-steps 60 --warmup 10 "
    "--lr 3e-3 --seed 9 --log-every 20 --eval-episodes 0 --quiet --json";
}  // namespace

TEST_CASE(
    "plare train on noisy data: saturation in the log and one warning; --alpha auto fixes it and "
    "is checkpointed") {
  fs::remove_all(work);
  fs::create_directories(work);
  {
    const auto ds = plare_test::noisy_linear_data<float>(40, 100, 1.4, 3);
    plare::io::save_dataset(work / "data", ds);
    auto labels = plare_test::return_labels(ds, 160, 64, 4);
    labels.source_dataset = "data";
    plare::io::save_preferences(work / "labels", labels);
  }

  const auto fixed = run_plare(common + " --steps 100 --out fixed");
  REQUIRE(fixed.code == 0);
  const auto s = last_line(fixed.out);
  CHECK(s["pairs"] == 144);  // 10% of 160 held out (the default --val-fraction 0.1)
  CHECK(s["validation"]["held_out"] == 16);
  CHECK(s["validation"]["scored_pairs"] == 16);
  CHECK(s["validation"]["accuracy"].get<double>() >= 0.0);
  CHECK(s["saturation_logit"].get<double>() == doctest::Approx(4.595).epsilon(1e-3));
  CHECK(s["alpha"]["mode"] == "fixed");
  CHECK(s["alpha"]["value"] == 0.1);
  REQUIRE(s["log"].size() == 5);  // steps 20, 40, 60 (end of BC), 80, 100
  CHECK(s["log"][2]["phase"] == "bc");
  CHECK(s["log"][3]["phase"] == "cpl");
  const auto d = s["diagnostics"];
  CHECK(d["step"] == 100);
  CHECK(d["saturated"].get<double>() > 0.95);
  CHECK(d["logit_mean"].get<double>() < -4.6);
  CHECK(d["grad_norm"].get<double>() > 0);
  for (const char* k : {"score_mean", "score_std", "logit_mean", "saturated", "grad_norm",
                        "accuracy", "loss", "lr"})
    CHECK(d.contains(k));
  // the training log file holds the same records
  std::ifstream log(work / "fixed" / "train_log.jsonl");
  std::size_t lines = 0;
  for (std::string line; std::getline(log, line); ++lines)
    CHECK(nlohmann::json::parse(line) == s["log"][lines]);
  CHECK(lines == 5);
  // one warning, naming the numbers and the options
  CHECK(count(fixed.err, "plare: warning:") == 1);
  CHECK(fixed.err.find("|biased logit| > 4.6") != std::string::npos);
  CHECK(fixed.err.find("--alpha auto") != std::string::npos);
  CHECK(fixed.err.find("--bias") != std::string::npos);
  REQUIRE(s["warnings"].size() == 1);

  const auto autod = run_plare(common + " --steps 100 --alpha auto --out auto");
  REQUIRE(autod.code == 0);
  const auto a = last_line(autod.out);
  CHECK(a["alpha"]["mode"] == "auto");
  CHECK(a["alpha"]["target"] == 2.3);
  CHECK(a["alpha"]["chosen"] == true);
  CHECK(a["alpha"]["chosen_at_step"] == 60);
  CHECK(a["alpha"]["segments"] == 288);
  const double alpha = a["alpha"]["value"].get<double>();
  CHECK(alpha == doctest::Approx(2.3 / a["alpha"]["median_abs_sum_log_pi"].get<double>()));
  CHECK(alpha < 0.1);
  CHECK(a["config"]["alpha"] == alpha);
  CHECK(a["log"][2]["alpha"] == 0.1);  // the BC window's scores were taken at the placeholder
  CHECK(a["log"][3]["alpha"] == alpha);
  CHECK(a["diagnostics"]["saturated"].get<double>() < 0.05);
  CHECK(a["warnings"].empty());
  CHECK(count(autod.err, "plare: warning:") == 0);
  const auto manifest =
      nlohmann::json::parse(slurp(work / "auto" / "checkpoint" / "manifest.json"));
  CHECK(manifest["config"]["alpha"] == alpha);
  CHECK(manifest["config"]["alpha_target"] == 2.3);

  // stopped after the choice and resumed from disk: the unbroken run's weights, and its alpha
  REQUIRE(run_plare(common + " --steps 70 --alpha auto --out part").code == 0);
  const auto resumed = run_plare(common + " --steps 100 --alpha auto --out part");
  REQUIRE(resumed.code == 0);
  const auto r = last_line(resumed.out);
  CHECK(r["resumed_from"] == 70);
  CHECK(r["alpha"]["value"] == alpha);
  CHECK(slurp(work / "part/checkpoint/parameters.npy") ==
        slurp(work / "auto/checkpoint/parameters.npy"));
  // the log keeps the records up to the checkpoint (20, 40, 60, 70); the first window after it
  // covers the 10 updates since, and the next one is the unbroken run's
  REQUIRE(r["log"].size() == 6);
  for (int i = 0; i < 3; ++i) CHECK(r["log"][i] == a["log"][i]);
  CHECK(r["log"][3]["step"] == 70);
  CHECK(r["log"][4]["step"] == 80);
  CHECK(r["log"][4]["updates"] == 10);
  CHECK(r["log"][5] == a["log"][4]);

  // --val-fraction 0: every label trained on, as before issue 25
  const auto all = run_plare(common + " --steps 80 --val-fraction 0 --out all");
  REQUIRE(all.code == 0);
  CHECK(last_line(all.out)["pairs"] == 160);
  CHECK(last_line(all.out)["validation"]["held_out"] == 0);
  // a different split is not resumed into
  const auto clash = run_plare(common + " --steps 100 --val-fraction 0.2 --out all");
  CHECK(clash.code == 2);
  CHECK(clash.err.find("--val-fraction") != std::string::npos);

  struct bad {
    std::string args, flag;
  };
  for (const auto& b :
       {bad{"--alpha fast", "--alpha"}, bad{"--alpha-target 1", "--alpha-target"},
        bad{"--alpha auto --alpha-target -1", "--alpha-target"},
        bad{"--val-fraction 1", "--val-fraction"}, bad{"--log-every 0", "--log-every"}}) {
    CAPTURE(b.args);
    const auto e =
        run_plare(common + " --steps 80 --out bad " + b.args);  // a warm-up that can finish
    CHECK(e.code == 2);
    CHECK(e.err.find(b.flag) != std::string::npos);
  }
}

// SPDX-License-Identifier: MIT
// plare train --eval-every and plare report, as a user runs them.
#include <doctest/doctest.h>

#include <algorithm>
#include <vector>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

TEST_CASE(
    "train --eval-every writes CPL's evaluation curve; resuming keeps it; report aggregates runs") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string();
  REQUIRE(run("generate --task point-mass --episodes 40 --seed 1 --out " + data).code == 0);
  REQUIRE(
      run("label --dataset " + data + " --pairs 200 --segment-length 20 --seed 2 --out " + labels)
          .code == 0);
  const std::string common =
      "train --dataset " + data + " --labels " + labels +
      " --algo cpl --hidden 16,16 --bc-steps 20 --warmup 10 --batch 16 --lr 1e-3"
      " --eval-every 20 --eval-episodes 4 --checkpoint-every 40 --quiet --seed ";
  const fs::path whole = d.path / "whole", split = d.path / "split", other = d.path / "other";
  REQUIRE(run(common + "1 --steps 120 --out " + whole.string()).code == 0);
  REQUIRE(run(common + "1 --steps 80 --out " + split.string()).code == 0);
  REQUIRE(run(common + "1 --steps 120 --out " + split.string()).code == 0);  // resumes at 80
  const std::string curve = slurp_binary(whole / "evaluations.jsonl");
  CHECK(std::count(curve.begin(), curve.end(), '\n') == 7);  // steps 0, 20, ..., 120
  CHECK(curve == slurp_binary(split / "evaluations.jsonl"));
  REQUIRE(run(common + "2 --steps 120 --out " + other.string()).code == 0);

  auto values = [&](const fs::path& p) {
    std::vector<double> v;
    std::ifstream in(p / "evaluations.jsonl");
    for (std::string line; std::getline(in, line);)
      v.push_back(nlohmann::json::parse(line)["success_rate"].get<double>());
    return v;
  };
  const auto a = values(whole), b = values(other);
  double best = -1;
  for (std::size_t i = 0; i + 3 <= a.size(); ++i)
    best =
        std::max(best, ((a[i] + a[i + 1] + a[i + 2]) / 3 + (b[i] + b[i + 1] + b[i + 2]) / 3) / 2);
  auto rep = run("report --runs " + whole.string() + " " + other.string() + " --window 3 --json");
  REQUIRE(rep.code == 0);
  CHECK(last_json_line(rep.out)["max"].get<double>() == doctest::Approx(best));
  auto too_wide = run("report --runs " + whole.string() + " --window 8");
  CHECK(too_wide.code == 2);
  CHECK(too_wide.err.find("only 7 evaluation points") != std::string::npos);
}

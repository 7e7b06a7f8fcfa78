// SPDX-License-Identifier: MIT
// The program's registries and exit codes, through real processes: a teacher registered in a
// test file (coin_teacher.cpp) is a `plare label --teacher` with its own options; bad usage exits
// 2, a bad file 1, a broken invariant 3, in every subcommand, each message with one "plare: ".
#include <doctest/doctest.h>

#include <fstream>
#include <string>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {
// the program with the coin teacher linked in; PLARE_CLI_PATH is the plain program
run_result run_coin(const std::string& args) { return run_program(PLARE_CLI_WITH_COIN, args); }

/// One "plare: " at the start of the message and none later: context is added once.
bool prefixed_once(const std::string& err) {
  return err.rfind("plare: ", 0) == 0 && err.find("plare: ", 7) == std::string::npos;
}
}  // namespace

TEST_CASE("a teacher registered in a test file is a plare label --teacher with typed options") {
  temp_dir d;
  const std::string data = (d.path / "pm").string();
  REQUIRE(run("generate --task point-mass --episodes 20 --seed 1 --out " + data).code == 0);

  const auto help = run_coin("label --help");
  REQUIRE(help.code == 0);
  CHECK(help.out.find("--p-second") != std::string::npos);
  CHECK(help.out.find("coin: test teacher") != std::string::npos);
  CHECK(run("label --help").out.find("--p-second") ==
        std::string::npos);  // the plain program has no coin

  const std::string args =
      "label --dataset " + data + " --pairs 40 --segment-length 10 --seed 3 --teacher coin";
  const auto all_second =
      run_coin(args + " --p-second 1 --out " + (d.path / "a").string() + " --json");
  REQUIRE(all_second.code == 0);
  auto j = last_json_line(all_second.out);
  CHECK(j["labels"] == 40);
  CHECK(j["second"] == 40);
  CHECK(j["teacher"] == "coin(p=1.000000)");
  const auto all_first =
      run_coin(args + " --p-second 0 --out " + (d.path / "b").string() + " --json");
  REQUIRE(all_first.code == 0);
  CHECK(last_json_line(all_first.out)["first"] == 40);
  // the store records the teacher's settings: another p-second on the same store is refused
  const auto refused = run_coin(args + " --p-second 0.5 --out " + (d.path / "a").string());
  CHECK(refused.code == 2);
  CHECK(refused.err.find("p_second: 1.0 in the store, 0.5 now") != std::string::npos);

  // typed options are checked by type and range; an option of another teacher is refused
  CHECK(run_coin(args + " --p-second 2 --out " + (d.path / "c").string()).code == 2);
  const auto wrong_teacher = run_coin("label --dataset " + data +
                                      " --pairs 5 --segment-length 10 --seed 3 --teacher oracle "
                                      "--p-second 0.3 --out " +
                                      (d.path / "c").string());
  CHECK(wrong_teacher.code == 2);
  CHECK(
      wrong_teacher.err.find("invalid --p-second: is an option of --teacher coin, not of oracle") !=
      std::string::npos);
  const auto unknown = run("label --dataset " + data + " --pairs 5 --seed 3 --teacher coin --out " +
                           (d.path / "c").string());
  CHECK(unknown.code == 2);
}

TEST_CASE("exit code 3: a broken invariant (an internal_error) from any part") {
  temp_dir d;
  const std::string data = (d.path / "pm").string();
  REQUIRE(run("generate --task point-mass --episodes 5 --seed 1 --out " + data).code == 0);
  const auto r = run_coin("label --dataset " + data +
                          " --pairs 5 --segment-length 10 --seed 3 --teacher coin "
                          "--fail-with internal --out " +
                          (d.path / "l").string());
  CHECK(r.code == 3);
  CHECK(r.err.find("plare: internal error: the coin teacher was told to fail") !=
        std::string::npos);
  CHECK(prefixed_once(r.err));
}

TEST_CASE("exit code 2: bad usage names the option, in every subcommand") {
  temp_dir d;
  const std::string data = (d.path / "pm").string();
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 1 --out " + data).code == 0);
  const std::string labels = (d.path / "labels").string();
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --seed 2 --teacher oracle --out " + labels)
              .code == 0);
  struct usage_case {
    const char* args;
    const char* says;
  };
  const std::string train = "train --dataset " + data + " --labels " + labels +
                            " --algo cpl --steps 2 --warmup 0 --out " + (d.path / "t").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"generate --task point-mass --episodes 0 --seed 1 --out " + (d.path / "g").string(),
       "--episodes"},
      {"generate --task point-mass --episodes 2 --seed 1 --mix expert=x --out " +
           (d.path / "g").string(),
       "invalid --mix"},
      {"info", "--dataset is required"},
      {"label --dataset " + data + " --pairs 5 --segment-length 80 --seed 1 --out " +
           (d.path / "l").string(),
       "invalid --segment-length: segments of 80 steps do not fit"},
      {"label --dataset " + data +
           " --pairs 5 --segment-length 10 --seed 1 --teacher noisy --accuracy 0.7 --out " +
           (d.path / "l").string(),
       "invalid --equal-rate: calibration needs both accuracy and equal-rate"},
      {"label --dataset " + data + " --pairs 5 --seed 1 --teacher sage --out " +
           (d.path / "l").string(),
       "--teacher"},
      {train + " --bc-steps -1", "invalid --bc-steps: must be >= 0, got -1"},
      {train + " --hidden 0", "invalid --hidden"},
      {train + " --batch 100000", "invalid --batch"},
      {"eval --task moon --policy " + (d.path / "t").string(), "unknown task 'moon'"},
      {"report --runs " + (d.path / "t").string() + " --window 0", "--window"},
      {"render --dataset " + data, "--episode is required"},
  };
  for (const auto& [args, says] : cases) {
    CAPTURE(args);
    const auto r = run(args);
    CHECK(r.code == 2);
    CHECK(r.err.find(says) != std::string::npos);
    CHECK(r.err.rfind("plare: ", 0) == 0);
    CHECK(r.err.find("plare: ", 7) == std::string::npos);
  }
}

TEST_CASE("exit code 1: a bad file names the file and the field, in every subcommand") {
  temp_dir d;
  const std::string data = (d.path / "pm").string(), small = (d.path / "small").string();
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 1 --out " + data).code == 0);
  REQUIRE(run("generate --task point-mass --episodes 3 --seed 1 --out " + small).code == 0);
  const std::string labels = (d.path / "labels").string();
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --seed 2 --teacher oracle --out " + labels)
              .code == 0);
  const std::string out = (d.path / "t").string();

  // labels used with another dataset than they were made from: a data_error naming the labels
  // file and the field that binds them (issue 15), not a usage error, and not "plare: invalid
  // pairs[k]: plare: ..."; the pairs' own range check is behind it (core tests)
  const auto outside = run("train --dataset " + small + " --labels " + labels +
                           " --algo cpl --steps 2 --warmup 0 --out " + out);
  CHECK(outside.code == 1);
  CHECK(outside.err.find(labels) != std::string::npos);
  CHECK(outside.err.find("field 'inputs.dataset.digest'") != std::string::npos);
  CHECK(prefixed_once(outside.err));

  // a corrupted labels.npy: a code that is not 0, 1 or -1
  {
    std::fstream f(fs::path(labels) / "labels.npy",
                   std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-1, std::ios::end);
    const char bad = 7;
    f.write(&bad, 1);
  }
  const auto corrupt = run("train --dataset " + data + " --labels " + labels +
                           " --algo cpl --steps 2 --warmup 0 --out " + out);
  CHECK(corrupt.code == 1);
  CHECK(corrupt.err.find("labels.npy") != std::string::npos);
  CHECK(prefixed_once(corrupt.err));

  const std::string missing = (d.path / "missing").string();
  const std::string empty = (d.path / "empty").string();  // a directory with no checkpoint in it
  fs::create_directories(empty);
  for (const std::string& args :
       {"info --dataset " + missing,
        "label --dataset " + missing + " --pairs 5 --seed 1 --out " + (d.path / "l").string(),
        "train --dataset " + missing + " --labels " + labels + " --algo cpl --out " + out,
        "eval --task point-mass --policy " + empty, "report --runs " + missing,
        "render --dataset " + missing + " --episode 0 --step 0 --out " +
            (d.path / "f.png").string()}) {
    CAPTURE(args);
    const auto r = run(args);
    if (args.rfind("render", 0) == 0 && r.err.find("MuJoCo") != std::string::npos)
      continue;  // a build without MuJoCo
    CHECK(r.code == 1);
    CHECK(r.err.find(args.rfind("eval", 0) == 0 ? empty : missing) != std::string::npos);
    CHECK(prefixed_once(r.err));
  }
}

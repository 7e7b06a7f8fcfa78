// SPDX-License-Identifier: MIT
// The program's durability rules as a careless or hostile user meets them (issue 15): output
// refusal and --force, one writer per output, checksums and input binding, NaN in data and in
// options, a diverging run stopping with its last good checkpoint, SIGTERM writing a checkpoint,
// a full disk (prlimit --fsize) leaving the old artifact and no temporary files, and the --json
// error line. Real processes, real files.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <plare/io/dataset_io.hpp>
#include <plare/io/label_store.hpp>
#include <thread>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {

const std::string small_train =
    " --hidden 16,16 --dropout 0 --bc-steps 5 --warmup 5 --batch 8 --seed 3 --eval-episodes 0 "
    "--quiet";

/// Names beside `dir` that the commit protocol leaves only while it works.
std::vector<std::string> leftovers(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".plare-") != std::string::npos)
      out.push_back(e.path().filename().string());
  return out;
}

pid_t spawn_plare(const std::string& args, const fs::path& log) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string cmd =
        "exec " + std::string(PLARE_CLI_PATH) + " " + args + " > " + log.string() + " 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

int wait_code(pid_t pid) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

TEST_CASE(
    "output rules: a new path or the same kind being resumed; anything else refused; --force "
    "replaces") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string();
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  const auto before = slurp_binary(fs::path(data) / "observations.npy");
  // generate onto an existing dataset: refused, the dataset untouched
  auto again = run("generate --task point-mass --episodes 12 --seed 2 --out " + data);
  CHECK(again.code == 2);
  CHECK(again.err.find("exists and is a trajectory dataset") != std::string::npos);
  CHECK(again.err.find("--force") != std::string::npos);
  CHECK(slurp_binary(fs::path(data) / "observations.npy") == before);
  // label --out onto the trajectory dataset: refused before any pair is asked
  auto onto = run("label --dataset " + data +
                  " --pairs 20 --segment-length 10 --teacher oracle --seed 1 --out " + data);
  CHECK(onto.code == 2);
  CHECK(onto.err.find(data + " exists and is a trajectory dataset") != std::string::npos);
  CHECK(!fs::exists(data + ".labels"));
  // a directory of something else is refused too
  fs::create_directories(d.path / "mine");
  std::ofstream(d.path / "mine" / "notes.txt") << "mine";
  auto other =
      run("generate --task point-mass --episodes 3 --seed 1 --out " + (d.path / "mine").string());
  CHECK(other.code == 2);
  CHECK(other.err.find("is a directory that is not a plare artifact") != std::string::npos);
  CHECK(fs::exists(d.path / "mine" / "notes.txt"));
  // --force replaces, atomically: the new dataset, nothing left beside it
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 2 --out " + data + " --force --quiet")
          .code == 0);
  CHECK(slurp_binary(fs::path(data) / "observations.npy") != before);
  CHECK(leftovers(d.path).empty());
  // label resumes its own preference dataset; train refuses a dataset as its run folder
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  auto train_onto = run("train --dataset " + data + " --labels " + labels + " --algo bc --steps 3" +
                        small_train + " --out " + data);
  CHECK(train_onto.code == 2);
  CHECK(train_onto.err.find("exists and is a trajectory dataset") != std::string::npos);
}

TEST_CASE(
    "train --force replaces a run folder atomically: the old run stays whole until the new one is "
    "committed") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string(),
                    out = (d.path / "run").string();
  REQUIRE(
      run("generate --task point-mass --episodes 20 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string base = "train --dataset " + data + " --labels " + labels +
                           " --algo bc --checkpoint-every 1" + small_train;
  REQUIRE(run(base + " --steps 8 --lr 1e-3 --out " + out).code == 0);
  const fs::path ckpt = fs::path(out) / "checkpoint";
  const auto old_params = slurp_binary(ckpt / "parameters.npy");
  const auto old_log = slurp_binary(fs::path(out) / "train_log.jsonl");
  // a forced run of another configuration, killed while it trains: it writes beside the old run
  const pid_t pid = spawn_plare(base + " --steps 100000000 --lr 2e-3 --force --out " + out,
                                d.path / "forced.log");
  fs::path staged;
  for (int i = 0; i < 400 && staged.empty(); ++i) {
    for (const auto& e : fs::directory_iterator(d.path))
      if (e.path().filename().string().find(".run.plare-stage-") == 0 &&
          fs::exists(e.path() / "checkpoint" / "manifest.json"))
        staged = e.path();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  REQUIRE_MESSAGE(!staged.empty(), slurp_binary(d.path / "forced.log"));
  // the forced run has checkpoints of its own, and the old run is untouched and loads
  CHECK(slurp_binary(ckpt / "parameters.npy") == old_params);
  CHECK(slurp_binary(fs::path(out) / "train_log.jsonl") == old_log);
  CHECK(run("eval --task point-mass --policy " + ckpt.string() + " --episodes 1 --seed 1 --quiet")
            .code == 0);
  ::kill(pid, SIGKILL);
  wait_code(pid);
  // the next open removes the killed run's staging directory and resumes the old run
  auto resumed = run(base + " --steps 10 --lr 1e-3 --out " + out + " --json");
  REQUIRE_MESSAGE(resumed.code == 0, resumed.err);
  CHECK(last_json_line(resumed.out)["resumed_from"] == 8);
  CHECK((resumed.out + resumed.err).find("recovered " + out + ": removed 1 ") != std::string::npos);
  CHECK(leftovers(d.path).empty());
  // a forced run that ends is switched in whole: the same weights as a fresh run, nothing beside
  auto forced = run(base + " --steps 6 --lr 2e-3 --force --out " + out + " --json");
  REQUIRE_MESSAGE(forced.code == 0, forced.err);
  CHECK(last_json_line(forced.out)["resumed_from"].is_null());
  CHECK(last_json_line(forced.out)["checkpoint"] == ckpt.string());
  REQUIRE(run(base + " --steps 6 --lr 2e-3 --out " + (d.path / "fresh").string()).code == 0);
  CHECK(slurp_binary(ckpt / "parameters.npy") ==
        slurp_binary(d.path / "fresh" / "checkpoint" / "parameters.npy"));
  CHECK(slurp_binary(fs::path(out) / "train_log.jsonl") ==
        slurp_binary(d.path / "fresh" / "train_log.jsonl"));
  CHECK(leftovers(d.path).empty());
  // SIGTERM ends a forced run with its checkpoint: it is committed, and the message says how to go
  // on
  const pid_t term =
      spawn_plare(base + " --steps 100000000 --lr 3e-3 --force --out " + out, d.path / "term.log");
  for (int i = 0; i < 400 && leftovers(d.path).empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(term, SIGTERM);
  CHECK(wait_code(term) == 1);
  const auto text = slurp_binary(d.path / "term.log");
  CHECK(text.find("checkpoint written to " + ckpt.string() +
                  ", rerun the same command without --force to continue") != std::string::npos);
  CHECK(plare::io::read_manifest(ckpt, "plare.checkpoint", 2)["config"]["lr"] == 3e-3);
  CHECK(leftovers(d.path).empty());
}

TEST_CASE("a kill while run.json is written leaves a temporary file that the next open removes") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string();
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string base = "train --dataset " + data + " --labels " + labels +
                           " --algo bc --steps 3" + small_train + " --out ";
  // what a kill before the rename leaves: the new folder with only a part of run.json's temporary
  const fs::path first = d.path / "first";
  fs::create_directories(first);
  std::ofstream(first / "run.json.plare-tmp-999999") << "{\"format\": \"plare.r";
  auto r = run(base + first.string());
  REQUIRE_MESSAGE(r.code == 0, r.err);
  CHECK(fs::exists(first / "run.json"));
  CHECK(leftovers(first).empty());
  // and one left in a run folder that has its run.json (a kill in another run's first write)
  std::ofstream(first / "run.json.plare-tmp-999998") << "{";
  REQUIRE(run(base + first.string()).code == 0);
  CHECK(leftovers(first).empty());
  // a directory with a stray temporary and a file of the user's is still not ours to take
  const fs::path mine = d.path / "mine";
  fs::create_directories(mine);
  std::ofstream(mine / "run.json.plare-tmp-999997") << "{";
  std::ofstream(mine / "notes.txt") << "mine";
  CHECK(run(base + mine.string()).code == 2);
  CHECK(fs::exists(mine / "notes.txt"));
}

TEST_CASE(
    "checksums and input binding: a changed file is named; labels and checkpoints of other inputs "
    "are refused") {
  temp_dir d;
  const std::string a = (d.path / "a").string(), b = (d.path / "b").string(),
                    la = (d.path / "la").string();
  REQUIRE(run("generate --task point-mass --episodes 12 --seed 1 --out " + a + " --quiet").code ==
          0);
  REQUIRE(run("generate --task point-mass --episodes 12 --seed 5 --out " + b + " --quiet").code ==
          0);
  REQUIRE(run("label --dataset " + a +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + la + " --quiet")
              .code == 0);
  // labels of dataset a with dataset b
  auto wrong = run("train --dataset " + b + " --labels " + la + " --algo bc --steps 3" +
                   small_train + " --out " + (d.path / "r1").string() + " --json");
  CHECK(wrong.code == 1);
  const auto j = last_json_line(wrong.out);
  CHECK(j["field"] == "inputs.dataset.digest");
  CHECK(j["file"].get<std::string>().find("la/manifest.json") != std::string::npos);
  CHECK(j["error"].get<std::string>().find("the labels were made from another dataset") !=
        std::string::npos);
  // a checkpoint resumed with other labels
  const std::string lb = (d.path / "lb").string(), run_dir = (d.path / "r2").string();
  REQUIRE(run("label --dataset " + a +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 2 --out " + lb + " --quiet")
              .code == 0);
  REQUIRE(run("train --dataset " + a + " --labels " + la + " --algo bc --steps 3" + small_train +
              " --out " + run_dir)
              .code == 0);
  auto other_labels = run("train --dataset " + a + " --labels " + lb + " --algo bc --steps 6" +
                          small_train + " --out " + run_dir);
  CHECK(other_labels.code == 1);
  CHECK(
      other_labels.err.find("field 'inputs.labels': the checkpoint was trained on other labels") !=
      std::string::npos);
  // a flipped byte in the checkpoint's parameters
  {
    std::fstream f(fs::path(run_dir) / "checkpoint" / "parameters.npy",
                   std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(140);
    f.put('\x7f');
  }
  auto bad_ckpt =
      run("eval --task point-mass --policy " + run_dir + "/checkpoint --episodes 2 --seed 1");
  CHECK(bad_ckpt.code == 1);
  CHECK(bad_ckpt.err.find("parameters.npy: field 'parameters': checksum mismatch") !=
        std::string::npos);
  // a checkpoint that exists is never silently ignored: without its manifest the run stops
  fs::remove(fs::path(run_dir) / "checkpoint" / "manifest.json");
  auto no_manifest = run("train --dataset " + a + " --labels " + la + " --algo bc --steps 6" +
                         small_train + " --out " + run_dir);
  CHECK(no_manifest.code == 1);
  CHECK(no_manifest.err.find("checkpoint/manifest.json: file is missing") != std::string::npos);
  // a flipped byte in a dataset array
  {
    std::fstream f(fs::path(a) / "states.npy", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(300);
    f.put('\x7f');
  }
  auto flipped = run("info --dataset " + a);
  CHECK(flipped.code == 1);
  CHECK(flipped.err.find("states.npy: field 'states': checksum mismatch") != std::string::npos);
}

TEST_CASE(
    "a label store from before the states fingerprint still resumes, and the program says the "
    "states went unchecked") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), l1 = (d.path / "l1").string();
  const fs::path store = d.path / "l1.labels";
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  const std::string label =
      "label --dataset " + data + " --pairs 30 --segment-length 10 --teacher oracle --seed 1 ";
  REQUIRE(run(label + "--out " + l1 + " --quiet").code == 0);
  // the same store as an older plare wrote it: the header's dataset entry without the states
  auto c = plare::io::read_label_store(store);
  REQUIRE(c.records.size() == 30);
  REQUIRE(c.settings["dataset"].erase("states_crc32c") == 1);
  REQUIRE(c.settings["dataset"].erase("state_dim") == 1);
  fs::remove(store);
  {
    auto s = plare::io::label_store::open_or_create(store, c.settings);
    for (const auto& r : c.records) s.append(r);
  }
  auto r =
      run(label + "--store " + store.string() + " --out " + (d.path / "l2").string() + " --json");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = last_json_line(r.out);
  CHECK(j["resumed_labels"] == 30);
  CHECK(j["asked"] == 0);
  CHECK(j["store_states_unchecked"] == true);
  CHECK((r.out + r.err).find("was made before label stores fingerprinted the dataset's states") !=
        std::string::npos);
  // a store this plare made is bound to the states: nothing unchecked
  auto fresh = run(label + "--out " + (d.path / "l3").string() + " --json --quiet");
  REQUIRE(fresh.code == 0);
  CHECK(last_json_line(fresh.out)["store_states_unchecked"] == false);
  CHECK(plare::io::read_label_store(d.path / "l3.labels")
            .settings["dataset"]
            .contains("states_crc32c"));
}

TEST_CASE("NaN in data and in options is refused, naming file, row and column or the option") {
  temp_dir d;
  const std::string data = (d.path / "data").string();
  REQUIRE(run("generate --task point-mass --episodes 6 --seed 1 --out " + data + " --quiet").code ==
          0);
  auto ds = plare::io::load_dataset<float>(data);
  (*ds.raw().actions)[static_cast<std::size_t>(9 * ds.action_dim() + 1)] = std::nanf("");
  plare::io::save_dataset(data, ds);
  auto info = run("info --dataset " + data + " --json");
  CHECK(info.code == 1);
  const auto j = last_json_line(info.out);
  CHECK(j["field"] == "actions");
  CHECK(j["error"].get<std::string>().find("non-finite value nan at row 9, column 1") !=
        std::string::npos);
  for (const std::string bad : {"--noise nan", "--noise inf", "--epsilon nan"}) {
    CAPTURE(bad);
    auto r = run("generate --task point-mass --episodes 2 --seed 1 --out " +
                 (d.path / "x").string() + " " + bad);
    CHECK(r.code == 2);
    // NaN passes CLI11's range checks and is caught by ours; CLI11 itself refuses inf as out of
    // range
    CHECK((r.err.find("must be a finite number") != std::string::npos ||
           r.err.find("not in range") != std::string::npos));
  }
  auto seed = run("generate --task point-mass --episodes 2 --seed -1 --out " +
                  (d.path / "x").string() + " --json");
  CHECK(seed.code == 2);
  CHECK(last_json_line(seed.out)["option"] == "--seed");
  CHECK(!fs::exists(d.path / "x"));
  auto acc = run("label --dataset " + data +
                 " --pairs 5 --segment-length 5 --teacher noisy --accuracy nan --seed 1 --out " +
                 (d.path / "l").string());
  CHECK(acc.code == 2);
}

TEST_CASE(
    "checked before paid work: sizes against free memory and non-UTF-8 paths are refused, naming "
    "the option") {
  temp_dir d;
  const std::string data = (d.path / "data").string();
  auto huge =
      run("generate --task point-mass --episodes 2000000000 --seed 1 --out " + data + " --json");
  CHECK(huge.code == 2);
  CHECK(last_json_line(huge.out)["option"] == "--episodes");
  CHECK(huge.err.find("MiB of free memory") != std::string::npos);
  CHECK(!fs::exists(data));
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  const std::string labels = (d.path / "labels").string();
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  auto net = run("train --dataset " + data + " --labels " + labels +
                 " --algo bc --steps 3 --hidden 200000,200000 --bc-steps 1 "
                 "--warmup 1 --batch 8 --seed 1 --eval-episodes 0 --quiet --out " +
                 (d.path / "r").string() + " --json");
  CHECK(net.code == 2);
  CHECK(last_json_line(net.out)["option"] == "--hidden");
  CHECK(net.err.find("MiB of free memory") != std::string::npos);
  // a path that is not UTF-8: refused before a single pair is asked (no store is created)
  const std::string bad = (d.path / "l\xff").string();
  auto utf =
      run("label --dataset " + data +
          " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out '" + bad + "' --json");
  CHECK(utf.code == 2);
  CHECK(utf.err.find("is not valid UTF-8") != std::string::npos);
  CHECK(!fs::exists(bad + ".labels"));
  CHECK(!fs::exists(bad));
}

TEST_CASE(
    "appended logs are never rewritten from the start on resume: the same file, its old lines "
    "kept") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string(),
                    out = (d.path / "run").string();
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string base =
      "train --dataset " + data + " --labels " + labels +
      " --algo bc --hidden 16,16 --dropout 0 --bc-steps 5 --warmup 5 --batch 8 --seed 3 --quiet "
      "--eval-every 2 --eval-episodes 1 --log-every 2 --checkpoint-every 4 --out " +
      out;
  REQUIRE(run(base + " --steps 4").code == 0);
  const fs::path evals = fs::path(out) / "evaluations.jsonl",
                 log = fs::path(out) / "train_log.jsonl";
  const auto evals_before = slurp_binary(evals), log_before = slurp_binary(log);
  REQUIRE(!evals_before.empty());
  REQUIRE(!log_before.empty());
  struct stat a {
  }, b{};
  REQUIRE(::stat(evals.c_str(), &a) == 0);
  REQUIRE(run(base + " --steps 8").code == 0);
  REQUIRE(::stat(evals.c_str(), &b) == 0);
  CHECK(a.st_ino == b.st_ino);  // appended in place, not replaced
  const auto evals_after = slurp_binary(evals), log_after = slurp_binary(log);
  CHECK(evals_after.size() > evals_before.size());
  CHECK(evals_after.compare(0, evals_before.size(), evals_before) == 0);
  CHECK(log_after.compare(0, log_before.size(), log_before) == 0);
  // and equal to an unbroken run's logs
  const std::string ref = (d.path / "ref").string();
  REQUIRE(run("train --dataset " + data + " --labels " + labels +
              " --algo bc --hidden 16,16 --dropout 0 --bc-steps 5 --warmup 5 --batch 8 --seed 3 "
              "--quiet --eval-every 2 "
              "--eval-episodes 1 --log-every 2 --checkpoint-every 4 --steps 8 --out " +
              ref)
              .code == 0);
  CHECK(evals_after == slurp_binary(fs::path(ref) / "evaluations.jsonl"));
}

TEST_CASE("the --json error line: error, file, field; exit codes 2 usage, 1 data") {
  auto missing = run("info --dataset /nonexistent/dir --json");
  CHECK(missing.code == 1);
  const auto j = last_json_line(missing.out);
  CHECK(j["error"].get<std::string>().find("/nonexistent/dir") != std::string::npos);
  CHECK(j.contains("file"));
  CHECK(j.contains("field"));
  CHECK(j["kind"] == "data");
  CHECK(j["exit_code"] == 1);
  auto usage = run("generate --task point-mass --seed 1 --json");
  CHECK(usage.code == 2);
  const auto u = last_json_line(usage.out);
  CHECK(u["kind"] == "usage");
  CHECK(u["error"].get<std::string>().find("--episodes is required") != std::string::npos);
}

TEST_CASE(
    "training stops at the first non-finite loss with step and batch, keeping the last good "
    "checkpoint") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string(),
                    out = (d.path / "run").string();
  REQUIRE(
      run("generate --task point-mass --episodes 20 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  auto r = run("train --dataset " + data + " --labels " + labels +
               " --algo bc --steps 50 --lr 1e30 --checkpoint-every 1" + small_train + " --out " +
               out + " --json");
  CHECK(r.code == 1);
  const auto j = last_json_line(r.out);
  const std::string e = j["error"].get<std::string>();
  CHECK(e.find("training diverged at step ") != std::string::npos);
  CHECK(e.find("batch of pairs ") != std::string::npos);
  const auto step_at = std::stoll(e.substr(e.find("at step ") + 8));
  const auto m = plare::io::read_manifest(fs::path(out) / "checkpoint", "plare.checkpoint", 2);
  CHECK(m["step"].get<long long>() == step_at);  // the state before the diverged update
  auto p =
      plare::io::read_npy<float>(fs::path(out) / "checkpoint" / "parameters.npy", "parameters");
  for (float x : p.data) REQUIRE(std::isfinite(x));
}

TEST_CASE(
    "SIGTERM during training writes a checkpoint and says where; the rerun continues from it") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string(),
                    out = (d.path / "run").string();
  REQUIRE(
      run("generate --task point-mass --episodes 20 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string args = "train --dataset " + data + " --labels " + labels +
                           " --algo bc --steps 2000000 --checkpoint-every 1000000 --lr 1e-3" +
                           small_train + " --out " + out;
  const auto log = d.path / "term.log";
  const pid_t pid = spawn_plare(args, log);
  // wait until training runs (the run folder exists), then a little more
  for (int i = 0; i < 200 && !fs::exists(fs::path(out) / "run.json"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, SIGTERM);
  const int code = wait_code(pid);
  const auto text = slurp_binary(log);
  CHECK(code == 1);
  CHECK(text.find("terminated (SIGTERM) at step ") != std::string::npos);
  CHECK(text.find("checkpoint written to " + out + "/checkpoint") != std::string::npos);
  const auto m = plare::io::read_manifest(fs::path(out) / "checkpoint", "plare.checkpoint", 2);
  const auto step = m["step"].get<long long>();
  CHECK(step > 0);
  CHECK(text.find("at step " + std::to_string(step) + " ") != std::string::npos);
  // the same command (fewer steps, so it ends) resumes from there
  auto again = run("train --dataset " + data + " --labels " + labels + " --algo bc --steps " +
                   std::to_string(step + 3) + " --checkpoint-every 1000000 --lr 1e-3" +
                   small_train + " --out " + out + " --json");
  REQUIRE(again.code == 0);
  CHECK(last_json_line(again.out)["resumed_from"] == step);
}

TEST_CASE(
    "one writer per output: a second train on the same --out is refused while the first runs") {
  temp_dir d;
  const std::string data = (d.path / "data").string(), labels = (d.path / "labels").string(),
                    out = (d.path / "run").string();
  REQUIRE(
      run("generate --task point-mass --episodes 20 --seed 1 --out " + data + " --quiet").code ==
      0);
  REQUIRE(run("label --dataset " + data +
              " --pairs 60 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string args = "train --dataset " + data + " --labels " + labels +
                           " --algo cpl --steps 2000000 --checkpoint-every 1000000" + small_train +
                           " --out " + out;
  const pid_t pid = spawn_plare(args, d.path / "first.log");
  for (int i = 0; i < 200 && !fs::exists(fs::path(out) / "run.json"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  auto second = run(args);
  CHECK(second.code == 2);
  CHECK(second.err.find("is being written by another process (pid ") != std::string::npos);
  ::kill(pid, SIGKILL);
  wait_code(pid);
}

TEST_CASE(
    "a full disk (prlimit --fsize) fails the write cleanly: the old artifact intact, no temporary "
    "files") {
  if (std::system("command -v prlimit > /dev/null 2>&1") != 0) {
    MESSAGE("prlimit not found (util-linux): skipped");
    return;
  }
  temp_dir d;
  const std::string data = (d.path / "data").string();
  REQUIRE(
      run("generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet").code ==
      0);
  const auto before = slurp_binary(fs::path(data) / "observations.npy");
  const auto manifest = slurp_binary(fs::path(data) / "manifest.json");
  // files of at most 20 kB: the 400-episode arrays do not fit
  auto r = run("--version > /dev/null; prlimit --fsize=20000 " + std::string(PLARE_CLI_PATH) +
               " generate --task point-mass --episodes 400 --seed 2 --force --quiet --out " + data);
  CHECK(r.code == 1);
  CHECK(r.err.find("File too large") != std::string::npos);
  // the message names the artifact asked for and its option, never the staging file
  CHECK(r.err.find(data + "/observations.npy: cannot write --out " + data +
                   ": write failed: File too large; " + data + " is unchanged") !=
        std::string::npos);
  CHECK(r.err.find(".plare-stage-") == std::string::npos);
  CHECK(slurp_binary(fs::path(data) / "observations.npy") == before);
  CHECK(slurp_binary(fs::path(data) / "manifest.json") == manifest);
  CHECK(leftovers(d.path).empty());
  CHECK(run("info --dataset " + data).code == 0);

  // the same for a training run replaced with --force: the checkpoint (1.7 kB) does not fit in
  // 1200 bytes, the messages and run.json do
  const std::string labels = (d.path / "labels").string(), out = (d.path / "run").string();
  REQUIRE(run("label --dataset " + data +
              " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels +
              " --quiet")
              .code == 0);
  const std::string train = "train --dataset " + data + " --labels " + labels +
                            " --algo bc --steps 5" + small_train + " --out " + out;
  REQUIRE(run(train).code == 0);
  const auto params = slurp_binary(fs::path(out) / "checkpoint" / "parameters.npy");
  auto t = run("--version > /dev/null; prlimit --fsize=1200 " + std::string(PLARE_CLI_PATH) + " " +
               train + " --force --lr 1e-2 --json");
  CHECK(t.code == 1);
  const auto j = last_json_line(t.out);
  CHECK(j["option"] == "--out");
  CHECK(j["file"] == out + "/checkpoint/parameters.npy");
  CHECK(j["error"].get<std::string>().find(
            "cannot write --out " + out + ": write failed: File too large; " + out +
            " is unchanged (the new run, written beside it, is removed)") != std::string::npos);
  CHECK(t.err.find(".plare-") == std::string::npos);
  CHECK(slurp_binary(fs::path(out) / "checkpoint" / "parameters.npy") == params);
  CHECK(leftovers(d.path).empty());
  CHECK(leftovers(out).empty());
}

TEST_CASE(
    "a full disk (a 256 kB tmpfs): the old artifact intact, no temporary files, the message names "
    "--out") {
  // the tmpfs is mounted in a private mount namespace (unshare -m) that ends with the script, so
  // a failing test leaves no mount behind; what the tmpfs held is copied out for the checks
  if (std::system("unshare -m sh -c 'd=$(mktemp -d) && mount -t tmpfs -o size=64k tmpfs $d' > "
                  "/dev/null 2>&1") != 0) {
    MESSAGE(
        "cannot mount a tmpfs here (needs root or CAP_SYS_ADMIN, and unshare): skipped; the "
        "prlimit --fsize case runs");
    return;
  }
  temp_dir d;
  const fs::path mnt = d.path / "mnt", copy = d.path / "copy";
  fs::create_directories(mnt);
  fs::create_directories(copy);
  const std::string P = PLARE_CLI_PATH, data = (mnt / "data").string(),
                    labels = (mnt / "labels").string(), out = (mnt / "run").string();
  const std::string train =
      " train --dataset " + data + " --labels " + labels + " --algo bc --steps 5" + small_train;
  const std::string script =
      "set -e; mount -t tmpfs -o size=256k tmpfs " + mnt.string() + "; " + P +
      " generate --task point-mass --episodes 12 --seed 1 --out " + data + " --quiet; " + P +
      " label --dataset " + data +
      " --pairs 40 --segment-length 10 --teacher oracle --seed 1 --out " + labels + " --quiet; " +
      P + train + " --out " + out + "; " + "cp -a " + data + " " + (copy / "data_before").string() +
      "; cp -a " + out + " " + (copy / "run_before").string() + "; " +
      // 400 episodes (about 1.3 MB) do not fit beside the old dataset
      "set +e; " + P +
      " generate --task point-mass --episodes 400 --seed 2 --force --quiet --out " + data +
      " --json > " + (d.path / "gen.out").string() + " 2> " + (d.path / "gen.err").string() +
      "; echo $? > " + (d.path / "gen.code").string() + "; " +
      // fill the disk, then a forced training run cannot write its checkpoint
      "head -c 1000000 /dev/zero > " + (mnt / "filler").string() + " 2> /dev/null; " + P + train +
      " --lr 1e-2 --force --out " + out + " --json > " + (d.path / "train.out").string() + " 2> " +
      (d.path / "train.err").string() + "; echo $? > " + (d.path / "train.code").string() + "; " +
      "rm -f " + (mnt / "filler").string() + "; cp -a " + mnt.string() + "/. " +
      (copy / "after").string() + "/";
  std::ofstream(d.path / "full.sh") << script << "\n";
  fs::create_directories(copy / "after");
  REQUIRE(std::system(("unshare -m sh " + (d.path / "full.sh").string()).c_str()) == 0);
  auto code = [&](const char* f) { return std::stoi(slurp_binary(d.path / f)); };
  // the dataset: refused for lack of space, named as asked for, the old version whole
  CHECK(code("gen.code") == 1);
  const auto gen_err = slurp_binary(d.path / "gen.err");
  CHECK(gen_err.find("No space left on device") != std::string::npos);
  CHECK(gen_err.find(": cannot write --out " + data + ": write failed: No space left on device; " +
                     data + " is unchanged") != std::string::npos);
  CHECK(gen_err.find(".plare-") == std::string::npos);
  CHECK(last_json_line(slurp_binary(d.path / "gen.out"))["option"] == "--out");
  for (const char* f : {"observations.npy", "actions.npy", "states.npy", "manifest.json"}) {
    CAPTURE(f);
    CHECK(slurp_binary(copy / "after" / "data" / f) == slurp_binary(copy / "data_before" / f));
  }
  // the forced run: refused, the old run folder whole
  CHECK(code("train.code") == 1);
  const auto train_err = slurp_binary(d.path / "train.err");
  CHECK(train_err.find("cannot write --out " + out + ": ") != std::string::npos);
  CHECK(train_err.find(out + " is unchanged") != std::string::npos);
  CHECK(train_err.find(".plare-") == std::string::npos);
  MESSAGE("generate: " << gen_err << "train: " << train_err);
  for (const char* f :
       {"checkpoint/parameters.npy", "checkpoint/manifest.json", "run.json", "train_log.jsonl"}) {
    CAPTURE(f);
    CHECK(slurp_binary(copy / "after" / "run" / f) == slurp_binary(copy / "run_before" / f));
  }
  // nothing beside the artifacts, nothing inside them
  CHECK(leftovers(copy / "after").empty());
  CHECK(leftovers(copy / "after" / "run").empty());
  CHECK(leftovers(copy / "after" / "data").empty());
}

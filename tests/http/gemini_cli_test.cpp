// SPDX-License-Identifier: MIT
// `plare label --teacher gemini` end to end, as a user runs it, against the fake API on
// loopback: point-mass data (it renders and restores states without MuJoCo), the key only in
// the environment, the summary on stdout, images dumped, a dry run that sends nothing, a resume
// that asks nothing again, a bad key that stops cleanly. The key is in no output and no file.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <plare/io/label_store.hpp>
#include <sstream>
#include <thread>

#include "fake_gemini.hpp"

namespace {

struct ran {
  int code = -1;
  std::string out;
};

ran run(const std::string& args, const std::string& key,
        const std::string& key_var = "GEMINI_API_KEY") {
  const std::string cmd =
      key_var + "='" + key + "' " + std::string(PLARE_CLI) + " " + args + " 2>&1";
  ran r;
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p);
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string slurp_tree(const std::filesystem::path& p) {
  std::string all;
  for (const auto& e : std::filesystem::recursive_directory_iterator(p))
    if (e.is_regular_file()) {
      std::ifstream in(e.path(), std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      all += ss.str();
    }
  return all;
}

double mean(const plare::rgb_image& f) {
  double s = 0;
  for (auto v : f.pixels) s += v;
  return s / static_cast<double>(f.pixels.size());
}

}  // namespace

TEST_CASE("plare label --teacher gemini against the fake API") {
  plare_test::fake_gemini fake;
  fake.composite = true;
  fake.frame_width = fake.frame_height = 64;
  fake.rule = [](const std::vector<plare::rgb_image>& a, const std::vector<plare::rgb_image>& b) {
    const double d = mean(b.back()) - mean(a.back());
    return std::string(d > 0.01 ? "second" : d < -0.01 ? "first" : "no difference");
  };
  fake.faults =
      plare_test::fault_rate(0.2, {plare_test::fault::overloaded, plare_test::fault::rate_limit});
  fake.start();
  const std::string dir =
      std::string(PLARE_TEST_BINARY_DIR) + "/tmp_gemini_cli_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 1 --out " + dir + "/pm --quiet",
              fake.key)
              .code == 0);
  const std::string common = "label --dataset " + dir +
                             "/pm --pairs 24 --segment-length 25 --seed 2 --teacher gemini "
                             "--model gemini-test-flash --base-url " +
                             fake.base_url() +
                             " --camera top --width 64 --height 64 --max-in-flight 6 --timeout 5 ";

  // dry run: requests built and written, nothing sent
  const auto dry =
      run(common + "--out " + dir + "/dry --dry-run 2 --dump-images " + dir + "/dry-images --json",
          fake.key);
  INFO(dry.out);
  REQUIRE(dry.code == 0);
  CHECK(fake.requests().empty());
  CHECK(dry.out.find("sent nothing") != std::string::npos);
  CHECK(std::filesystem::exists(dir + "/dry-images/pair0_stage1.json"));
  int pngs = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/dry-images"))
    pngs += e.path().extension() == ".png";
  CHECK(pngs == 4);

  // the run
  const auto r =
      run(common + "--out " + dir + "/labels --dump-images " + dir + "/sent --json", fake.key);
  INFO(r.out);
  REQUIRE(r.code == 0);
  const auto last = r.out.substr(r.out.rfind('\n', r.out.size() - 2) + 1);
  const auto j = nlohmann::json::parse(last);
  CHECK(j["labels"] == 24);
  CHECK(j["failures"] == 0);
  CHECK(j["vlm"]["input_tokens"].get<long long>() > 0);
  CHECK(j["vlm"]["estimated_cost_usd"].get<double>() > 0);
  CHECK(fake.problems().empty());
  const auto asked = fake.requests().size();

  // rerun: resumed, nothing asked again (one model check only)
  const auto again = run(common + "--out " + dir + "/labels --json", fake.key);
  REQUIRE(again.code == 0);
  CHECK(fake.requests().size() == asked + 1);

  // another camera is another setting: refused, naming it
  const auto other = run("label --dataset " + dir +
                             "/pm --pairs 24 --segment-length 25 --seed 2 --teacher gemini --model "
                             "gemini-test-flash --base-url " +
                             fake.base_url() + " --camera nope --out " + dir + "/labels",
                         fake.key);
  CHECK(other.code == 2);
  CHECK(other.out.find("camera") != std::string::npos);

  // a bad key: the model check stops before any pair, naming GEMINI_API_KEY, never the key
  const auto bad = run(common + "--out " + dir + "/bad", "wrong-key-77ab");
  CHECK(bad.code == 2);
  CHECK(bad.out.find("GEMINI_API_KEY") != std::string::npos);
  CHECK(bad.out.find("wrong-key-77ab") == std::string::npos);
  // no key at all
  const auto none = run(common + "--out " + dir + "/none", "");
  CHECK(none.code == 2);
  CHECK(none.out.find("GEMINI_API_KEY") != std::string::npos);

  // the key appears in no output and no file
  for (const auto* out : {&dry.out, &r.out, &again.out, &other.out})
    CHECK(out->find(fake.key) == std::string::npos);
  CHECK(slurp_tree(dir).find(fake.key) == std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "plare label --teacher openai --both-orders against the fake's chat/completions endpoint") {
  plare_test::fake_gemini fake;
  fake.composite = true;
  fake.frame_width = fake.frame_height = 64;
  fake.rule = [](const std::vector<plare::rgb_image>&, const std::vector<plare::rgb_image>&) {
    return std::string("first");
  };
  fake.faults =
      plare_test::fault_rate(0.2, {plare_test::fault::overloaded, plare_test::fault::rate_limit});
  fake.start();
  const std::string dir =
      std::string(PLARE_TEST_BINARY_DIR) + "/tmp_openai_cli_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 1 --out " + dir + "/pm --quiet",
              fake.key)
              .code == 0);
  const std::string common = "label --dataset " + dir +
                             "/pm --pairs 12 --segment-length 25 --seed 2 --teacher openai "
                             "--base-url " +
                             fake.base_url() +
                             "/v1 --camera top --width 64 --height 64 --max-in-flight 6 "
                             "--timeout 5 --both-orders ";
  // the model is required: a local server's id is not guessed
  const auto nomodel = run(common + "--out " + dir + "/nomodel", fake.key, "OPENAI_API_KEY");
  CHECK(nomodel.code == 2);
  CHECK(nomodel.out.find("--model") != std::string::npos);
  // a judge that always answers "first": every label equal, agreement 0%, first in both orders
  const auto r = run(common + "--model gemini-test-flash --out " + dir + "/labels --json", fake.key,
                     "OPENAI_API_KEY");
  INFO(r.out);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(r.out.substr(r.out.rfind('\n', r.out.size() - 2) + 1));
  CHECK(j["labels"] == 12);
  CHECK(j["equal"] == 12);
  CHECK(j["vlm"]["both_orders"]["agreement"] == 0.0);
  CHECK(j["vlm"]["both_orders"]["first_share_ab"] == 1.0);
  CHECK(j["vlm"]["both_orders"]["first_share_ba"] == 1.0);
  CHECK(j["vlm"]["estimated_cost_usd"] == 0.0);  // a local server: no prices unless given
  CHECK(r.out.find("agreement 0.000%") != std::string::npos);
  for (const auto& q : fake.requests()) CHECK(q.bearer == fake.key);
  CHECK(fake.problems().empty());
  // a bad key stops before any pair, naming OPENAI_API_KEY and not the key
  const auto bad = run(common + "--model gemini-test-flash --out " + dir + "/bad", "wrong-key-91xx",
                       "OPENAI_API_KEY");
  CHECK(bad.code == 2);
  CHECK(bad.out.find("OPENAI_API_KEY") != std::string::npos);
  CHECK(bad.out.find("wrong-key-91xx") == std::string::npos);
  // a server without constrained output: the run falls back to plain parsing and says so
  fake.reject_response_format = "openai";
  const auto plain = run(common + "--model gemini-test-flash --out " + dir + "/plain --json",
                         fake.key, "OPENAI_API_KEY");
  INFO(plain.out);
  REQUIRE(plain.code == 0);
  const auto pj =
      nlohmann::json::parse(plain.out.substr(plain.out.rfind('\n', plain.out.size() - 2) + 1));
  CHECK(pj["labels"] == 12);
  CHECK(pj["failures"] == 0);
  CHECK(pj["vlm"]["response_format_fallback"].get<std::string>().find(
            "rejected response_format json_schema") != std::string::npos);
  CHECK(plain.out.find("note: the server rejected response_format") != std::string::npos);
  CHECK(fake.format_rejections() >= 1);
  CHECK(fake.format_rejections() <=
        12);  // at most the requests in flight (6 pairs, both orders) when the first was refused
  CHECK(r.out.find(fake.key) == std::string::npos);
  CHECK(slurp_tree(dir).find(fake.key) == std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "plare label --teacher gemini --batch-api: the online labels; kill -9 while a job is polled, "
    "the rerun polls it") {
  plare_test::fake_gemini fake;
  fake.composite = true;
  fake.frame_width = fake.frame_height = 64;
  fake.rule = [](const std::vector<plare::rgb_image>& a, const std::vector<plare::rgb_image>& b) {
    const double d = mean(b.back()) - mean(a.back());
    return std::string(d > 0.01 ? "second" : d < -0.01 ? "first" : "no difference");
  };
  fake.batch_pending_seconds = 0.2;
  fake.batch_running_seconds = 1.0;  // long enough for the kill to land while the job runs
  fake.start();
  const std::string dir =
      std::string(PLARE_TEST_BINARY_DIR) + "/tmp_gemini_batch_cli_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  REQUIRE(run("generate --task point-mass --episodes 30 --seed 1 --out " + dir + "/pm --quiet",
              fake.key)
              .code == 0);
  const std::string common = "label --dataset " + dir +
                             "/pm --pairs 16 --segment-length 25 --seed 2 --teacher gemini "
                             "--model gemini-test-flash --base-url " +
                             fake.base_url() + " --camera top --width 64 --height 64 --timeout 5 ";
  const auto online = run(common + "--out " + dir + "/online --json", fake.key);
  INFO(online.out);
  REQUIRE(online.code == 0);
  const std::string batch_cmd =
      common + "--batch-api --batch-poll 0.05 --batch-poll-max 0.2 --out " + dir + "/batch";
  // the batch run in the background, killed with SIGKILL once `ready` holds
  auto run_and_kill = [&](const std::function<bool()>& ready) {
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      ::setenv("GEMINI_API_KEY", fake.key.c_str(), 1);
      const std::string cmd =
          "exec " + std::string(PLARE_CLI) + " " + batch_cmd + " > " + dir + "/killed.log 2>&1";
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), nullptr);
      ::_exit(127);
    }
    int status = 0;
    bool exited = false;
    for (int i = 0; i < 3000 && !exited; ++i) {  // at most 30 s
      if (ready()) break;
      exited = ::waitpid(pid, &status, WNOHANG) == pid;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    REQUIRE_FALSE(exited);
    ::kill(pid, SIGKILL);
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    CHECK(WIFSIGNALED(status));
  };
  // killed while stage 1's job is polled
  run_and_kill([&] { return fake.batch_creates() == 1 && fake.batch_polls() >= 1; });
  CHECK(fake.batch_creates() == 1);
  // the rerun polls that job (no second stage-1 job), submits stage 2, and is killed polling it
  int polls_at_stage2 = -1;
  run_and_kill([&] {
    if (fake.batch_creates() == 2 && polls_at_stage2 < 0) polls_at_stage2 = fake.batch_polls();
    return polls_at_stage2 >= 0 && fake.batch_polls() > polls_at_stage2;
  });
  CHECK(fake.batch_creates() == 2);
  // the last rerun collects stage 2: still two jobs in all, the online run's labels
  const auto done = run(batch_cmd + " --json", fake.key);
  INFO(done.out);
  REQUIRE(done.code == 0);
  CHECK(fake.batch_creates() == 2);
  const auto j =
      nlohmann::json::parse(done.out.substr(done.out.rfind('\n', done.out.size() - 2) + 1));
  CHECK(j["labels"] == 16);
  CHECK(j["failures"] == 0);
  CHECK(j["vlm"]["batch_api"] == true);
  CHECK(j["vlm"]["jobs_created"] == 0);  // this run created none
  CHECK(done.out.find("Gemini Batch API") != std::string::npos);
  auto labels = [](const std::string& store) {
    std::map<plare::index, int> m;
    for (const auto& r : plare::io::read_label_store(store).records)
      if (r.result.ok()) m[r.pair_index] = r.result.value->code();
    return m;
  };
  const auto a = labels(dir + "/online.labels"), b = labels(dir + "/batch.labels");
  CHECK(a.size() == 16);
  CHECK(a == b);
  CHECK(fake.problems().empty());
  // --batch-api is Gemini's: refused for another teacher
  const auto other =
      run("label --dataset " + dir +
              "/pm --pairs 4 --seed 2 --teacher openai --model m --batch-api --out " + dir + "/x",
          fake.key, "OPENAI_API_KEY");
  CHECK(other.code == 2);
  CHECK(other.out.find("--batch-api") != std::string::npos);
  CHECK(slurp_tree(dir).find(fake.key) == std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "the standalone fake (fake_vlm_server, examples/experiments/gemini-small.sh): plare label "
    "--teacher gemini through $PLARE_VLM_BASE_URL, every request valid, the server's exit clean") {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::path(PLARE_TEST_BINARY_DIR) / ("tmp_fake_vlm_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path url_file = dir / "url", log = dir / "server.log";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string cmd = "exec " + std::string(PLARE_FAKE_VLM_SERVER) + " --url-file " +
                            url_file.string() + " > " + log.string() + " 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 200 && !fs::exists(url_file); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  REQUIRE(fs::exists(url_file));
  std::string url, first;
  std::ifstream(url_file) >> url;
  std::getline(std::ifstream(log), first);
  const auto k = first.find("key "), comma = first.find(',', k);
  REQUIRE(k != std::string::npos);
  const std::string key = first.substr(k + 4, comma - k - 4);
  REQUIRE(
      run("generate --task point-mass --episodes 30 --seed 1 --out " + dir.string() + "/pm --quiet",
          key)
          .code == 0);
  // the URL only in the environment, as gemini-small.sh gives it
  const auto r = run("label --dataset " + dir.string() +
                         "/pm --pairs 12 --segment-length 25 --seed 2 --teacher gemini "
                         "--model gemini-2.5-flash --camera top --out " +
                         dir.string() + "/labels --quiet --json",
                     key, "PLARE_VLM_BASE_URL='" + url + "' GEMINI_API_KEY");
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(r.out.find("\"labels\":12") != std::string::npos);
  CHECK(r.out.find("\"failures\":0") != std::string::npos);
  ::kill(pid, SIGTERM);
  int st = 0;
  REQUIRE(::waitpid(pid, &st, 0) == pid);
  std::stringstream all;
  all << std::ifstream(log).rdbuf();
  INFO(all.str());
  CHECK(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);  // 1: a request the fake refused
  CHECK(all.str().find("24 distinct bodies answered, 0 problems") != std::string::npos);
  fs::remove_all(dir);
}

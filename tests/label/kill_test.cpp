// SPDX-License-Identifier: MIT
// kill -9 at random moments of a labelling run (a child process with a slow teacher and 8
// requests in flight), then restart, again and again. After every kill: every acknowledged
// record is in the store exactly once, and no (pair, attempt) is there twice. At the end:
// exactly N labels, every pair labelled once, no labelled pair ever asked again, and the same
// answers as an uninterrupted in-process run.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <plare/io/label_run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "label_test_util.hpp"

namespace {

constexpr int N = 600;  // pairs
constexpr int in_flight = 8;
constexpr double delay = 0.03;     // seconds per answer (uniform 15-45 ms)
constexpr double fail_rate = 0.1;  // seeded failures
constexpr int kills_wanted = 24;

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    // quiet child: its stdout would interleave with doctest's
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

std::vector<std::vector<std::string>> read_lines(const std::filesystem::path& p) {
  std::vector<std::vector<std::string>> out;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::vector<std::string> w;
    for (std::string x; s >> x;) w.push_back(x);
    out.push_back(w);
  }
  return out;
}

}  // namespace

TEST_CASE("kill -9 at random moments: nothing acknowledged lost, nothing asked twice, N labels") {
  plare_test::temp_dir dir("kill");
  const auto store = dir.path / "labels.store";
  const auto acks = dir.path / "acks.txt";
  const auto calls = dir.path / "calls.txt";
  const std::uint64_t seed = std::getenv("PLARE_KILL_SEED")
                                 ? std::strtoull(std::getenv("PLARE_KILL_SEED"), nullptr, 10)
                                 : 20261213;
  MESSAGE("kill schedule seed " << seed << " (set PLARE_KILL_SEED to replay another)");
  plare::rng g(seed);

  // pair -> index, as the driver's sampler makes them
  const auto ds = plare_test::random_dataset(40, 50, 123);
  const plare::uniform_pair_sampler sampler{10, 5};
  std::map<std::array<plare::index, 4>, int> index_of;
  for (int k = 0; k < N; ++k) {
    const auto p = sampler.pair(ds, k);
    index_of[{p.first.episode, p.first.start, p.second.episode, p.second.start}] = k;
  }
  REQUIRE(index_of.size() == N);

  // state of the store before each run: records per pair, whether labelled
  struct before_run {
    std::set<int> has_record, failed, labelled;
    bool retry = false;
  };
  std::vector<before_run> runs;
  auto snapshot = [&](bool retry) {
    before_run b;
    b.retry = retry;
    if (std::filesystem::exists(store)) {
      const auto c = plare::io::read_label_store(store);
      std::map<int, bool> latest;
      for (const auto& r : c.records) latest[static_cast<int>(r.pair_index)] = r.result.ok();
      for (auto [k, ok] : latest) {
        b.has_record.insert(k);
        (ok ? b.labelled : b.failed).insert(k);
      }
    }
    return b;
  };
  const auto check_store = [&](int run) {
    if (!std::filesystem::exists(store)) return std::pair<std::size_t, std::uint64_t>{0, 0};
    const auto c = plare::io::read_label_store(store);  // throws on corruption: the test fails
    std::map<std::pair<int, int>, int> count;
    for (const auto& r : c.records) count[{static_cast<int>(r.pair_index), r.attempt}]++;
    for (const auto& entry :
         count)  // no structured bindings: clang 14 cannot capture them in doctest's lambdas
      CHECK_MESSAGE(entry.second == 1, "pair " << entry.first.first << " attempt "
                                               << entry.first.second << " recorded " << entry.second
                                               << " times");
    std::size_t acked = 0;
    for (const auto& w : read_lines(acks)) {
      REQUIRE(w.size() == 3);
      const std::pair<int, int> key{std::stoi(w[1]), std::stoi(w[2])};
      CHECK_MESSAGE(count.count(key) == 1, "run " << run << ": acknowledged pair " << key.first
                                                  << " attempt " << key.second
                                                  << " is missing from the store");
      ++acked;
    }
    return std::pair<std::size_t, std::uint64_t>{acked, c.torn_bytes};
  };

  auto args = [&](int run, bool retry) {
    return std::vector<std::string>{PLARE_LABEL_KILL_DRIVER,
                                    store.string(),
                                    acks.string(),
                                    calls.string(),
                                    std::to_string(run),
                                    std::to_string(N),
                                    std::to_string(in_flight),
                                    std::to_string(delay),
                                    std::to_string(fail_rate),
                                    retry ? "1" : "0",
                                    run % 3 == 2 ? "threads" : "async"};
  };

  int kills = 0, finished_early = 0, torn_seen = 0, run = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (kills < kills_wanted) {
    const bool retry = plare::bernoulli(g, 0.5);
    runs.push_back(snapshot(retry));
    if (runs.back().labelled.size() == N) break;
    const pid_t pid = spawn(args(run, retry));
    // a random moment: from "still starting up" to "well into labelling"
    const auto wait_us = static_cast<long>(plare::uniform(g, 0.0, 150000.0));
    std::this_thread::sleep_for(std::chrono::microseconds(wait_us));
    ::kill(pid, SIGKILL);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      ++kills;
    else {
      ++finished_early;
      CHECK_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0),
                    "driver run " << run << " failed, status " << status);
    }
    const auto [acked, torn] = check_store(run);
    if (torn) ++torn_seen;
    ++run;
  }
  const double kill_phase =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto after_kills = plare::io::read_label_store(store);
  std::set<int> labelled_after_kills;
  for (const auto& r : after_kills.records)
    if (r.result.ok()) labelled_after_kills.insert(static_cast<int>(r.pair_index));

  // now let it finish: retry failures until every pair has a label
  int finishing_runs = 0;
  for (; finishing_runs < 20; ++finishing_runs) {
    runs.push_back(snapshot(true));
    if (runs.back().labelled.size() == N) {
      runs.pop_back();
      break;
    }
    const pid_t pid = spawn(args(run, true));
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0),
                    "finishing run " << run << " status " << status);
    check_store(run);
    ++run;
  }
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // ---- the final store: exactly N labels, one per pair
  const auto c = plare::io::read_label_store(store);
  CHECK(c.torn_bytes == 0);
  std::map<int, int> labels_per_pair;
  for (const auto& r : c.records)
    if (r.result.ok()) labels_per_pair[static_cast<int>(r.pair_index)]++;
  CHECK(labels_per_pair.size() == N);
  for (const auto& entry : labels_per_pair)
    CHECK_MESSAGE(entry.second == 1,
                  "pair " << entry.first << " has " << entry.second << " labels");

  // ---- the teacher's calls: per run, only pairs without a record (or failed, when retrying)
  std::map<int, std::multiset<int>> asked;  // run -> pairs
  long long total_calls = 0;
  for (const auto& w : read_lines(calls)) {
    REQUIRE(w.size() == 5);
    const auto it =
        index_of.find({std::stol(w[1]), std::stol(w[2]), std::stol(w[3]), std::stol(w[4])});
    REQUIRE(it != index_of.end());
    asked[std::stoi(w[0])].insert(it->second);
    ++total_calls;
  }
  int violations = 0;
  long long lost_in_flight = 0;
  for (const auto& [r, pairs] : asked) {
    REQUIRE(r < static_cast<int>(runs.size()));
    const auto& b = runs[static_cast<std::size_t>(r)];
    for (int k : std::set<int>(pairs.begin(), pairs.end())) {
      if (pairs.count(k) != 1) ++violations;            // asked twice in one run
      if (b.labelled.count(k)) ++violations;            // asked after its label was stored
      if (b.failed.count(k) && !b.retry) ++violations;  // failure retried unasked
    }
  }
  CHECK(violations == 0);
  lost_in_flight = total_calls - static_cast<long long>(c.records.size());
  CHECK(lost_in_flight >= 0);
  CHECK(lost_in_flight <= static_cast<long long>(kills) * in_flight);  // at most K lost per kill

  // ---- the same answers as one uninterrupted run (per pair: the whole attempt history)
  plare_test::temp_dir ref_dir("kill_ref");
  plare::slow_teacher_options o;
  o.delay_seconds = 0;
  o.failure_rate = fail_rate;
  plare::slow_teacher<> teacher(o);
  plare::io::label_run_options opt;
  opt.store = ref_dir.path / "ref.store";
  opt.pairs = N;
  opt.seed = 11;
  opt.max_in_flight = 8;
  opt.dataset_path = "random_dataset(40,50,123)";
  for (int i = 0; i < 30; ++i) {
    if (plare::io::run_labelling(ds, sampler, plare_test::three_frames{}, teacher, opt)
            .summary.labelled == N)
      break;
    opt.retry_failed = true;
  }
  const auto ref = plare::io::read_label_store(opt.store);
  auto history = [](const plare::io::store_contents& s) {
    std::map<int, std::vector<std::pair<int, int>>> h;
    for (const auto& r : s.records)
      h[static_cast<int>(r.pair_index)].push_back(
          {r.attempt, r.result.ok() ? r.result.value->code() : 99});
    for (auto& [k, v] : h) std::sort(v.begin(), v.end());
    return h;
  };
  CHECK(history(c) == history(ref));

  MESSAGE("kills " << kills << ", runs that finished before their kill " << finished_early
                   << ", stores with a torn tail " << torn_seen
                   << ", labelled after the kill phase " << labelled_after_kills.size() << "/" << N
                   << ", finishing runs " << finishing_runs << ", records " << c.records.size()
                   << " (" << c.records.size() - N << " failures kept), teacher calls "
                   << total_calls << ", lost in flight at kills " << lost_in_flight
                   << ", kill phase " << kill_phase << " s, total " << total << " s");
  CHECK(kills >= 20);
}

// SPDX-License-Identifier: MIT
// What must hold for the Gemini teacher (issue 12), on real MuJoCo drawer-open data and real
// HTTP over loopback against the fake API:
// - 300 pairs, 16 in flight, every retryable fault at 20 % of first and second attempts, the
//   backoff shortened by an accelerated clock: every pair ends with the label the rule gives
//   for the frames this test renders itself, compared pixel for pixel by the fake; no pair is
//   asked again after a delivered answer; every request carries the key header; the key is in
//   no file;
// - SIGKILL mid-run, then reruns: every recorded answer is kept, at most the in-flight requests
//   are asked again, and the final labels equal the unbroken run's.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <map>
#include <plare/io/dataset_io.hpp>
#include <plare/io/label_run.hpp>
#include <plare/select/frames.hpp>
#include <set>
#include <sstream>

#include "drawer_fixture.hpp"
#include "fake_gemini.hpp"

namespace {

/// Every stored state rendered once by the test itself, looked up by pixel hash.
struct frame_table {
  std::vector<plare::rgb_image> frames;  // by global step
  std::vector<plare::index> episode_of, step_of;
  std::multimap<std::size_t, std::size_t> by_hash;

  static std::size_t hash(const plare::rgb_image& f) {
    return std::hash<std::string_view>{}(
        std::string_view(reinterpret_cast<const char*>(f.pixels.data()), f.pixels.size()));
  }
  explicit frame_table(const plare::trajectory_dataset<double>& ds) {
    auto env = plare_test::drawer_env();
    for (plare::index e = 0; e < ds.episode_count(); ++e) {
      const auto span = ds.episode(e);
      for (plare::index t = 0; t < span.length; ++t) {
        const auto col = ds.states().col(span.begin + t);
        env.restore_state(
            std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
        frames.push_back(
            env.render(plare_test::frame_size, plare_test::frame_size, plare_test::camera));
        episode_of.push_back(e);
        step_of.push_back(t);
        by_hash.emplace(hash(frames.back()), frames.size() - 1);
      }
    }
  }
  /// "" if `seg` is, pixel for pixel, the frames at steps s + {0, 36, 63} of one episode.
  std::string check(const std::vector<plare::rgb_image>& seg,
                    const std::vector<plare::index>& offsets) const {
    if (seg.size() != offsets.size())
      return "a segment with " + std::to_string(seg.size()) + " frames";
    auto [lo, hi] = by_hash.equal_range(hash(seg[0]));
    for (auto it = lo; it != hi; ++it) {
      const std::size_t g0 = it->second;
      bool all = true;
      for (std::size_t i = 0; i < seg.size() && all; ++i) {
        const std::size_t g = g0 + static_cast<std::size_t>(offsets[i] - offsets[0]);
        all = g < frames.size() && episode_of[g] == episode_of[g0] &&
              frames[g].pixels == seg[i].pixels;
      }
      if (all) return {};
    }
    return "a segment whose frames match no stored steps at offsets 0, 36, 63";
  }
  const plare::rgb_image& at(const plare::trajectory_dataset<double>& ds,
                             const plare::segment_ref& s, plare::index t) const {
    return frames[static_cast<std::size_t>(ds.episode(s.episode).begin + s.start + t)];
  }
};

[[maybe_unused]] std::string slurp_tree(const std::filesystem::path& p) {
  std::string all;
  if (!std::filesystem::exists(p)) return all;
  auto add = [&](const std::filesystem::path& f) {
    std::ifstream in(f, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    all += ss.str();
  };
  if (std::filesystem::is_regular_file(p))
    add(p);
  else
    for (const auto& e : std::filesystem::recursive_directory_iterator(p))
      if (e.is_regular_file()) add(e.path());
  return all;
}

struct shared_setup {
  plare::trajectory_dataset<double> ds = plare_test::drawer_dataset();
  frame_table table{ds};
  std::vector<plare::index> offsets = plare::plare_frames().select(plare_test::segment_length);
};
shared_setup& setup() {
  static shared_setup s;
  return s;
}

std::string expected(const plare::pair_ref& p) {
  const auto& s = setup();
  std::vector<plare::rgb_image> a{s.table.at(s.ds, p.first, 63)}, b{s.table.at(s.ds, p.second, 63)};
  const auto v = plare_test::brighter_last(a, b);
  return v == "first" ? "first" : v == "second" ? "second" : "equal";
}

void configure(plare_test::fake_gemini& f) {
  f.composite = true;
  f.frame_width = f.frame_height = plare_test::frame_size;
  f.slow_seconds = 2.5;
  f.rule = plare_test::brighter_last;
  f.check = [](const std::vector<plare::rgb_image>& seg) {
    return setup().table.check(seg, setup().offsets);
  };
  f.faults = plare_test::fault_rate(0.2, plare_test::retryable_faults());
}

std::string dir_for(const std::string& name) {
  const auto d =
      std::string(PLARE_TEST_BINARY_DIR) + "/tmp_" + name + "_" + std::to_string(::getpid());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace

/// The 300-pair run with teacher T (Gemini's native API, or the OpenAI-compatible one on the
/// fake's /v1 endpoint): the same faults, the same must-holds.
template <class Teacher>
void run_300(bool openai) {
  auto& s = setup();
  REQUIRE(s.ds.has_states());
  plare_test::fake_gemini fake(64);
  configure(fake);
  fake.start();
  const auto dir = dir_for(openai ? "openai300" : "gemini300");
  auto o = [&] {
    if constexpr (std::is_same_v<Teacher, plare::http::openai_teacher>)
      return plare_test::drawer_openai_options(fake.base_url() + "/v1", fake.key, 50);
    else
      return plare_test::drawer_teacher_options(fake.base_url(), fake.key, 50);
  }();
  o.dump_images = dir + "/sent";
  Teacher teacher(o);
  teacher.check_model();
  const auto renderer = plare_test::drawer_renderer();
  renderer.check(s.ds, "drawer dataset");
  const plare::uniform_pair_sampler sampler{plare_test::segment_length, 11};
  plare::io::label_run_options opt;
  opt.store = dir + "/labels.store";
  opt.pairs = 300;
  opt.seed = 3;
  opt.max_in_flight = 16;
  opt.extra_settings = teacher.settings();
  const auto res =
      plare::io::run_labelling(s.ds, sampler, plare::plare_frames(), renderer, teacher, opt);
  MESSAGE("mode " << res.summary.mode << ", " << res.summary.seconds << " s, fake max in flight "
                  << fake.max_in_flight() << ", frames from the cache " << renderer.cache_hits());
  CHECK(res.summary.labelled == 300);
  CHECK(res.summary.failed == 0);
  std::map<std::pair<std::string, std::string>, int>
      same;  // identical (a, b) pairs are asked per pair
  int differ = 0;
  for (plare::index k = 0; k < 300; ++k) {
    const auto p = sampler.pair(s.ds, k);
    const auto& rec = res.latest[static_cast<std::size_t>(k)];
    REQUIRE(rec);
    REQUIRE_MESSAGE(rec->result.ok(), rec->result.error);
    differ += std::string(plare::to_string(rec->result.value->value)) != expected(p);
    auto n = [](const plare::segment_ref& r) {
      return std::to_string(r.episode) + "/" + std::to_string(r.start);
    };
    ++same[{n(p.first), n(p.second)}];
    const nlohmann::json raw = nlohmann::json::parse(rec->result.raw);
    CHECK(raw["analysis"].get<std::string>().find("VERDICT=") != std::string::npos);
    CHECK(rec->result.input_tokens > 0);
  }
  CHECK(differ == 0);
  int dup_bodies = 0;
  for (const auto& e : same) dup_bodies += e.second > 1 ? 2 : 0;  // its stage 1 and stage 2
  CHECK(fake.answered_twice() == dup_bodies);
  const auto problems = fake.problems();
  CHECK(problems.empty());
  for (std::size_t i = 0; i < std::min<std::size_t>(problems.size(), 5); ++i) MESSAGE(problems[i]);
  const auto log = fake.requests();
  for (const auto& q : log) {
    CHECK((openai ? q.bearer : q.api_key_header) == fake.key);
    CHECK(q.query_key.empty());
  }
  const auto faults = fake.fault_counts();
  for (const auto f : plare_test::retryable_faults()) {
    CAPTURE(plare_test::fault_name(f));
    CHECK(faults.count(f) == 1);  // every kind happened
  }
  // the fake still counts a request the client gave up on (a reply slower than the timeout, a
  // dropped connection) until its handler returns, while the client has already sent the retry:
  // a small excess over the 16 the client keeps is the fake's accounting (seen once: 18)
  CHECK(fake.max_in_flight() <= 16 + 4);
  // the key is in no file
  plare::io::save_preferences(dir + "/prefs", res.preferences);
  const std::string files = slurp_tree(dir);
  CHECK(files.size() > 10000);
  CHECK(files.find(fake.key) == std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "300 drawer-open pairs, 16 in flight, 20% retryable faults: the rule's labels, each asked "
    "once") {
  run_300<plare::http::gemini_teacher>(false);
}
TEST_CASE(
    "the OpenAI-compatible teacher: 300 drawer-open pairs, 16 in flight, 20% retryable faults, the "
    "same must-holds") {
  run_300<plare::http::openai_teacher>(true);
}

TEST_CASE(
    "SIGKILL mid-run, then reruns: recorded answers kept, at most the in-flight asked again, same "
    "labels") {
  auto& s = setup();
  plare_test::fake_gemini fake(64);
  configure(fake);
  fake.faults = plare_test::fault_rate(
      0.2,
      {plare_test::fault::overloaded, plare_test::fault::rate_limit, plare_test::fault::dropped});
  fake.start();
  const auto dir = dir_for("geminikill");
  plare::io::save_dataset(dir + "/data", s.ds);
  const std::string store = dir + "/labels.store";
  constexpr int N = 60, K = 8;
  const plare::uniform_pair_sampler sampler{plare_test::segment_length, 11};

  auto spawn = [&]() {
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      const int null = ::open("/dev/null", O_WRONLY);
      ::dup2(null, 1);
      ::setenv("GEMINI_API_KEY", fake.key.c_str(), 1);
      ::execl(PLARE_GEMINI_KILL_DRIVER, PLARE_GEMINI_KILL_DRIVER, (dir + "/data").c_str(),
              store.c_str(), fake.base_url().c_str(), std::to_string(N).c_str(),
              std::to_string(K).c_str(), PLARE_PROMPTS_DIR, nullptr);
      ::_exit(127);
    }
    return pid;
  };
  auto labels_in_store = [&]() {
    std::map<plare::index, std::string> out;
    if (!std::filesystem::exists(store)) return out;
    const auto c = plare::io::read_label_store(store);
    for (const auto& r : c.records)
      if (r.result.ok()) out[r.pair_index] = std::string(plare::to_string(r.result.value->value));
    return out;
  };

  plare::rng g(77);
  int kills = 0;
  std::map<plare::index, std::string> seen;
  auto size = [&] {
    std::error_code ec;
    const auto n = std::filesystem::file_size(store, ec);
    return ec ? std::uintmax_t{0} : n;
  };
  for (int run = 0; run < 4; ++run) {
    const pid_t pid = spawn();
    // kill mid-run: a random moment after the run's first new record is in the store
    auto base = size();
    int status = 0;
    bool exited = false;
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        exited = true;
        break;
      }
      const auto now = size();
      if (base == 0 && now > 0) {  // the first run: the store's header has just appeared
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        base = size();
        continue;
      }
      if (now > base || std::chrono::steady_clock::now() - t0 > std::chrono::seconds(30)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (!exited) {
      std::this_thread::sleep_for(std::chrono::duration<double>(plare::uniform(g, 0.0, 0.5)));
      ::kill(pid, SIGKILL);
      REQUIRE(::waitpid(pid, &status, 0) == pid);
    }
    if (WIFSIGNALED(status))
      ++kills;
    else
      REQUIRE_MESSAGE(WEXITSTATUS(status) == 0,
                      "the driver failed with exit code " << WEXITSTATUS(status));
    const auto now = labels_in_store();
    for (const auto& [k, v] : seen) {  // every answer recorded before is still there, unchanged
      REQUIRE(now.count(k));
      CHECK(now.at(k) == v);
    }
    seen = now;
    if (static_cast<int>(seen.size()) == N) break;
  }
  // finish without a kill
  if (static_cast<int>(seen.size()) < N) {
    const pid_t pid = spawn();
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    REQUIRE(WIFEXITED(status));
    REQUIRE(WEXITSTATUS(status) == 0);
    seen = labels_in_store();
  }
  MESSAGE(kills << " kills");
  CHECK(kills >= 2);
  REQUIRE(static_cast<int>(seen.size()) == N);
  // the same labels as an unbroken run would give (the rule on the test's own frames)
  for (plare::index k = 0; k < N; ++k) CHECK(seen.at(k) == expected(sampler.pair(s.ds, k)));
  // re-asked after a delivered answer: only what was in flight at a kill (both stages count)
  std::map<std::pair<std::string, std::string>, int> same;
  for (plare::index k = 0; k < N; ++k) {
    const auto p = sampler.pair(s.ds, k);
    auto n = [](const plare::segment_ref& r) {
      return std::to_string(r.episode) + "/" + std::to_string(r.start);
    };
    ++same[{n(p.first), n(p.second)}];
  }
  int dup_bodies = 0;
  for (const auto& e : same) dup_bodies += e.second > 1 ? 2 : 0;
  MESSAGE("bodies answered more than once: " << fake.answered_twice() << " (" << dup_bodies
                                             << " from identical pairs)");
  CHECK(fake.answered_twice() - dup_bodies <= 2 * K * kills);
  CHECK(fake.problems().empty());
  std::filesystem::remove_all(dir);
}

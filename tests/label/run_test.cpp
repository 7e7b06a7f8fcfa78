// SPDX-License-Identifier: MIT
// Labelling runs in-process: order independence across serial / threads / async, resume,
// refused settings, failures kept and retried, a stop in the middle.
#include <doctest/doctest.h>

#include <atomic>
#include <map>
#include <plare/io/label_run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <set>

#include "label_test_util.hpp"

namespace {

using seg = plare::segment_view<float>;

/// Wraps a slow teacher and hides what the test wants hidden, to force each concurrency path.
template <bool ThreadSafe>
struct sync_wrapper {
  using teacher_concept = plare::teacher_tag;
  static constexpr bool thread_safe = ThreadSafe;
  plare::slow_teacher<>* inner;
  std::string name() const { return inner->name(); }
  plare::teacher_result label(const seg& a, const seg& b, plare::rng& g) {
    return inner->label(a, b, g);
  }
};

plare::slow_teacher_options slow(double delay, double fail) {
  plare::slow_teacher_options o;
  o.delay_seconds = delay;
  o.failure_rate = fail;
  return o;
}

plare::io::label_run_options options(const std::filesystem::path& store, plare::index n,
                                     plare::index k) {
  plare::io::label_run_options o;
  o.store = store;
  o.pairs = n;
  o.seed = 42;
  o.max_in_flight = k;
  o.dataset_path = "random_dataset(30,40,7)";
  return o;
}

const auto ds = plare_test::random_dataset(30, 40, 7);
const plare::uniform_pair_sampler sampler{8, 3};
const plare_test::three_frames frames;

/// (ok, label code, raw) per pair, for comparing runs.
std::vector<std::tuple<bool, int, std::string>> answers(const plare::io::label_run_result& r) {
  std::vector<std::tuple<bool, int, std::string>> out;
  for (const auto& l : r.latest) {
    REQUIRE(l.has_value());
    out.emplace_back(l->result.ok(), l->result.ok() ? l->result.value->code() : 99, l->result.raw);
  }
  return out;
}

}  // namespace

TEST_CASE("serial, thread-pool and async runs give the same answers for every pair") {
  plare_test::temp_dir dir("modes");
  const plare::index N = 120;
  plare::slow_teacher<> t_async(slow(0.004, 0.2));
  plare::slow_teacher<> t_inner(slow(0.004, 0.2));
  sync_wrapper<false> t_serial{&t_inner};
  sync_wrapper<true> t_threads{&t_inner};

  const auto a =
      plare::io::run_labelling(ds, sampler, frames, t_serial, options(dir.path / "serial", N, 8));
  const auto b =
      plare::io::run_labelling(ds, sampler, frames, t_threads, options(dir.path / "threads", N, 8));
  const auto c =
      plare::io::run_labelling(ds, sampler, frames, t_async, options(dir.path / "async", N, 16));
  CHECK(a.summary.mode == "serial");
  CHECK(b.summary.mode == "threads(8)");
  CHECK(c.summary.mode == "async(16)");
  CHECK(answers(a) == answers(b));
  CHECK(answers(a) == answers(c));
  CHECK(a.summary.labelled + a.summary.failed == N);
  CHECK(a.summary.failed > 5);  // seeded failures at 20%
  CHECK(a.summary.failed < 45);
  CHECK(a.preferences.size() == a.summary.labelled);
  CHECK(t_async.calls() == N);
  CHECK(t_inner.calls() == 2 * N);
  // labels agree with the return order of the two segments
  for (const auto& r : a.preferences.records) {
    const double ra = seg(ds, r.pair.first).rewards().sum(),
                 rb = seg(ds, r.pair.second).rewards().sum();
    CHECK(r.value == (rb > ra ? plare::label::second() : plare::label::first()));
  }
}

TEST_CASE("many in flight really overlap: 64 requests of 50 ms take far less than 3.2 s") {
  plare_test::temp_dir dir("overlap");
  plare::slow_teacher<> t(slow(0.05, 0.0));
  const auto r = plare::io::run_labelling(ds, sampler, frames, t, options(dir.path / "s", 64, 16));
  CHECK(r.summary.labelled == 64);
  CHECK(r.summary.seconds < 1.0);
}

TEST_CASE("a stopped run resumes where it stopped and asks nothing twice") {
  plare_test::temp_dir dir("resume");
  const plare::index N = 100;
  const auto store = dir.path / "s";
  plare::slow_teacher<> t1(slow(0.002, 0.0));
  plare::io::label_run_callbacks stop_early;
  int seen = 0;
  stop_early.on_record = [&](const plare::io::store_record&) {
    if (++seen == 30) throw std::runtime_error("stop requested");
  };
  CHECK_THROWS_WITH(
      plare::io::run_labelling(ds, sampler, frames, t1, options(store, N, 4), stop_early),
      "stop requested");
  const auto partial = plare::io::read_label_store(store).records.size();
  CHECK(partial >= 30);
  CHECK(partial <= 34);  // the requests in flight when it stopped are still recorded
  CHECK(t1.calls() == static_cast<long long>(partial));

  plare::slow_teacher<> t2(slow(0.002, 0.0));
  const auto r = plare::io::run_labelling(ds, sampler, frames, t2, options(store, N, 4));
  CHECK(t2.calls() == N - static_cast<long long>(partial));
  CHECK(r.summary.resumed_labels == static_cast<plare::index>(partial));
  CHECK(r.summary.labelled == N);
  CHECK(r.preferences.size() == N);

  // a third run asks nothing
  plare::slow_teacher<> t3(slow(0.002, 0.0));
  const auto again = plare::io::run_labelling(ds, sampler, frames, t3, options(store, N, 4));
  CHECK(t3.calls() == 0);
  CHECK(again.summary.asked == 0);
  CHECK(again.preferences.size() == N);

  // and the result equals one uninterrupted run
  plare::slow_teacher<> t4(slow(0.0, 0.0));
  const auto whole =
      plare::io::run_labelling(ds, sampler, frames, t4, options(dir.path / "whole", N, 4));
  CHECK(answers(whole) == answers(again));
}

TEST_CASE("failures are kept, not counted as labels, and retried only with retry_failed") {
  plare_test::temp_dir dir("retry");
  const plare::index N = 80;
  const auto store = dir.path / "s";
  plare::slow_teacher<> t(slow(0.0, 0.3));
  const auto first = plare::io::run_labelling(ds, sampler, frames, t, options(store, N, 4));
  REQUIRE(first.summary.failed > 0);
  CHECK(first.preferences.size() == first.summary.labelled);
  CHECK(first.summary.labelled + first.summary.failed == N);
  for (const auto& l : first.latest)
    if (!l->result.ok()) CHECK(l->result.error.find("503") != std::string::npos);

  const auto calls0 = t.calls();
  const auto no_retry = plare::io::run_labelling(ds, sampler, frames, t, options(store, N, 4));
  CHECK(t.calls() == calls0);
  CHECK(no_retry.summary.failed == first.summary.failed);

  auto o = options(store, N, 4);
  o.retry_failed = true;
  const auto retry = plare::io::run_labelling(ds, sampler, frames, t, o);
  CHECK(t.calls() == calls0 + first.summary.failed);
  CHECK(retry.summary.retried == first.summary.failed);
  CHECK(retry.summary.retried_ok + retry.summary.failed == first.summary.failed);
  CHECK(retry.summary.labelled == first.summary.labelled + retry.summary.retried_ok);
  // retries draw afresh: at 30% most of them succeed
  CHECK(retry.summary.retried_ok > 0);
  // the store keeps both the failure and the retry's record
  const auto c = plare::io::read_label_store(store);
  CHECK(c.records.size() == static_cast<std::size_t>(N + first.summary.failed));
  for (const auto& r : c.records)
    if (r.attempt == 1) CHECK(!first.latest[static_cast<std::size_t>(r.pair_index)]->result.ok());
}

TEST_CASE("different settings are refused, naming the setting and both values") {
  plare_test::temp_dir dir("mismatch");
  const auto store = dir.path / "s";
  plare::slow_teacher<> t(slow(0.0, 0.0));
  plare::io::run_labelling(ds, sampler, frames, t, options(store, 20, 2));

  auto o = options(store, 20, 2);
  o.seed = 43;
  try {
    plare::io::run_labelling(ds, sampler, frames, t, o);
    FAIL("a different seed was accepted");
  } catch (const plare::config_error& e) {
    CHECK(e.option() == "seed");
    CHECK(std::string(e.what()).find("seed: 42 in the store, 43 now") != std::string::npos);
  }
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(ds, plare::uniform_pair_sampler{9, 3}, frames, t,
                                                options(store, 20, 2)),
                       doctest::Contains("sampler: \"uniform(length=8,seed=3)\" in the store, "
                                         "\"uniform(length=9,seed=3)\" now"),
                       plare::config_error);
  plare::slow_teacher<> other(slow(0.0, 0.5));
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(ds, sampler, frames, other, options(store, 20, 2)),
                       doctest::Contains("teacher:"), plare::config_error);
  const auto ds2 = plare_test::random_dataset(30, 40, 8);  // same shape, other data
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(ds2, sampler, frames, t, options(store, 20, 2)),
                       doctest::Contains("dataset.crc32c"), plare::config_error);
  // concurrency and the dataset's path are not settings
  auto moved = options(store, 20, 7);
  moved.dataset_path = "/elsewhere";
  CHECK(plare::io::run_labelling(ds, sampler, frames, t, moved).summary.labelled == 20);
}

/// `random_dataset(30, 40, 7)` with 3-D simulator states `offset + t` (the same observations,
/// actions and rewards whatever the offset).
plare::trajectory_dataset<float> with_states(double offset) {
  plare::trajectory_dataset<float> out(2, 1, 3, true);
  for (plare::index e = 0; e < ds.episode_count(); ++e) {
    const auto b = ds.episode_offsets()[static_cast<std::size_t>(e)],
               n = ds.episode_offsets()[static_cast<std::size_t>(e) + 1] - b;
    Eigen::MatrixXd st(3, n);
    for (plare::index t = 0; t < n; ++t) st.col(t).setConstant(offset + static_cast<double>(t));
    out.add_episode(ds.observations().middleCols(b, n), ds.actions().middleCols(b, n),
                    ds.rewards().middleCols(b, n), st,
                    std::vector<std::uint8_t>(static_cast<std::size_t>(n), 0));
  }
  return out;
}

TEST_CASE(
    "the store is bound to the dataset's states too: other states are refused, naming "
    "dataset.states_crc32c") {
  plare_test::temp_dir dir("states");
  const auto store = dir.path / "s";
  plare::slow_teacher<> t(slow(0.0, 0.0));
  const auto a = with_states(0.0), b = with_states(0.5);
  REQUIRE(a.observations() == b.observations());
  const auto first = plare::io::run_labelling(a, sampler, frames, t, options(store, 20, 2));
  CHECK(!first.summary.states_unchecked);
  CHECK(plare::io::read_label_store(store).settings["dataset"]["state_dim"] == 3);
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(b, sampler, frames, t, options(store, 20, 2)),
                       doctest::Contains("dataset.states_crc32c"), plare::config_error);
  CHECK(plare::io::run_labelling(a, sampler, frames, t, options(store, 20, 2))
            .summary.resumed_labels == 20);
}

TEST_CASE(
    "a store from before the states fingerprint resumes on the rest of the dataset and says the "
    "states went unchecked") {
  plare_test::temp_dir dir("old_store");
  const auto store = dir.path / "s";
  plare::slow_teacher<> t(slow(0.0, 0.0));
  const auto a = with_states(0.0);
  // the header an older plare wrote: the dataset entry without state_dim and states_crc32c
  auto old = plare::io::label_run_settings(a, sampler, frames, t, options(store, 20, 2));
  REQUIRE(old["dataset"].erase("states_crc32c") == 1);
  REQUIRE(old["dataset"].erase("state_dim") == 1);
  { auto s = plare::io::label_store::open_or_create(store, old); }
  const auto r = plare::io::run_labelling(a, sampler, frames, t, options(store, 20, 2));
  CHECK(r.summary.states_unchecked);
  CHECK(r.summary.labelled == 20);
  CHECK(plare::io::run_labelling(with_states(0.5), sampler, frames, t, options(store, 20, 2))
            .summary.resumed_labels == 20);
  // the rest is still compared
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(plare_test::random_dataset(30, 40, 8), sampler,
                                                frames, t, options(store, 20, 2)),
                       doctest::Contains("dataset.crc32c"), plare::config_error);
}

TEST_CASE("a fixed pair list (CPL's layout) is a sampler too") {
  plare_test::temp_dir dir("fixed");
  plare::rng g(5);
  const plare::fixed_pair_sampler fixed{plare::sample_cpl_pairs(ds, 30, 8, g)};
  plare::slow_teacher<> t(slow(0.0, 0.0));
  const auto r = plare::io::run_labelling(ds, fixed, frames, t, options(dir.path / "s", 30, 3));
  REQUIRE(r.preferences.size() == 30);
  for (std::size_t i = 0; i < 30; ++i) CHECK(r.preferences.records[i].pair == fixed.pairs[i]);
  CHECK_THROWS_AS(plare::io::run_labelling(ds, fixed, frames, t, options(dir.path / "s2", 31, 3)),
                  plare::config_error);
}

TEST_CASE("a teacher that fails everything stops the run after max_failures_in_a_row") {
  plare_test::temp_dir dir("broken");
  plare::slow_teacher<> t(slow(0.0, 1.0));
  auto o = options(dir.path / "s", 200, 4);
  o.max_failures_in_a_row = 10;
  CHECK_THROWS_WITH_AS(plare::io::run_labelling(ds, sampler, frames, t, o),
                       doctest::Contains("after 10 failed requests in a row"), plare::error);
  const auto c = plare::io::read_label_store(o.store);
  CHECK(c.records.size() >= 10);
  CHECK(c.records.size() <= 18);  // plus what was in flight or answered but not yet seen
  CHECK(t.calls() == static_cast<long long>(c.records.size()));
  // successes reset the count: 30% failures never trip a limit of 10 on 200 pairs... by chance
  // only with probability ~ 200 * 0.3^10 = 1e-3; with this seed it does not
  plare::slow_teacher<> flaky(slow(0.0, 0.3));
  auto o2 = options(dir.path / "s2", 200, 4);
  o2.max_failures_in_a_row = 10;
  CHECK(plare::io::run_labelling(ds, sampler, frames, flaky, o2).summary.labelled > 100);
}

TEST_CASE(
    "N is not a setting: a larger N asks only the new pairs, a smaller one returns the first N") {
  plare_test::temp_dir dir("grow");
  const auto store = dir.path / "s";
  plare::slow_teacher<> t(slow(0.0, 0.0));
  const auto small = plare::io::run_labelling(ds, sampler, frames, t, options(store, 30, 2));
  CHECK(t.calls() == 30);
  const auto big = plare::io::run_labelling(ds, sampler, frames, t, options(store, 50, 2));
  CHECK(t.calls() == 50);
  CHECK(big.summary.resumed_labels == 30);
  CHECK(big.preferences.size() == 50);
  for (std::size_t i = 0; i < 30; ++i)
    CHECK(big.preferences.records[i].pair == small.preferences.records[i].pair);
  const auto fewer = plare::io::run_labelling(ds, sampler, frames, t, options(store, 10, 2));
  CHECK(t.calls() == 50);
  CHECK(fewer.preferences.size() == 10);
  CHECK(fewer.summary.beyond == 40);
  // CPL's layout depends on N, and its sampler's name says so: refused
  plare::rng g1(5), g2(5);
  const plare::fixed_pair_sampler f30{plare::sample_cpl_pairs(ds, 30, 8, g1)};
  const plare::fixed_pair_sampler f40{plare::sample_cpl_pairs(ds, 40, 8, g2)};
  plare::io::run_labelling(ds, f30, frames, t, options(dir.path / "cpl", 30, 2));
  CHECK_THROWS_WITH_AS(
      plare::io::run_labelling(ds, f40, frames, t, options(dir.path / "cpl", 40, 2)),
      doctest::Contains("sampler: \"fixed(n=30"), plare::config_error);
}

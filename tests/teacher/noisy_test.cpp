// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>

#include "teacher_fixture.hpp"

using seg = plare::segment_view<double>;
using return_oracle = plare::oracle_teacher<plare::partial_return>;
static_assert(plare::Teacher<plare::noisy_teacher<return_oracle>, seg>);
static_assert(plare::is_thread_safe_teacher<plare::noisy_teacher<return_oracle>>);

namespace {
plare::agreement measure(const plare::noisy_teacher<return_oracle>& t,
                         const std::vector<plare::pair_ref>& pairs, std::uint64_t seed) {
  const auto& ds = plare_test::point_mass_data();
  plare::agreement a;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    seg x(ds, pairs[i].first), y(ds, pairs[i].second);
    auto g = plare::rng::stream(seed, i);
    const auto r = t.label(x, y, g);
    a.add(*r.value, return_oracle::compare(t.inner().score(x), t.inner().score(y), 0.0));
  }
  return a;
}
}  // namespace

TEST_CASE("calibrated noisy teachers hit the paper's VLM rates within 2 points on 20k pairs") {
  const auto& ds = plare_test::point_mass_data();
  return_oracle oracle(plare::partial_return{});
  plare::rng g(77);
  const auto calib_pairs = plare::sample_uniform_pairs(ds, 20000, 16, g);
  const auto test_pairs = plare::sample_uniform_pairs(ds, 20000, 16, g);  // held out
  const auto diffs =
      plare::score_differences(oracle, ds, std::span<const plare::pair_ref>(calib_pairs));
  struct target {
    const char* task;
    double accuracy, equal, flip, bias;
  };
  for (auto t : {target{"drawer-open", 0.7002, 0.0303, 0.0, 0.0},
                 target{"sweep-into", 0.6942, 0.1141, 0.0, 0.1},
                 target{"plate-slide", 0.8067, 0.3553, 0.05, 0.0},
                 target{"door-open", 0.7001, 0.1032, 0.0, -0.15}}) {
    CAPTURE(t.task);
    const auto m = plare::calibrate_noise(diffs, t.accuracy, t.equal, t.flip, t.bias);
    plare::noisy_teacher<return_oracle> noisy(oracle, m);
    const auto a = measure(noisy, test_pairs, 5);
    CHECK(std::abs(a.accuracy() - t.accuracy) < 0.02);
    CHECK(std::abs(a.equal_rate() - t.equal) < 0.02);
  }
}

TEST_CASE("the error model: threshold, temperature, flip and position bias") {
  plare::rng g(1);
  plare::noise_model m;
  m.equal_threshold = 0.5;
  CHECK(m.apply(0.4, g).is_equal());
  CHECK(m.apply(-0.4, g).is_equal());
  CHECK(m.apply(0.6, g) == plare::label::second());
  CHECK(m.apply(-0.6, g) == plare::label::first());
  plare::noise_model flip_all;
  flip_all.flip = 1.0;
  CHECK(flip_all.apply(3.0, g) == plare::label::first());
  plare::noise_model biased;
  biased.position_bias = -1.0;
  CHECK(biased.apply(3.0, g) == plare::label::first());
  // Bradley-Terry: P(second | d = T) = sigmoid(1)
  plare::noise_model bt;
  bt.temperature = 2.0;
  int second = 0;
  const int n = 40000;
  for (int i = 0; i < n; ++i) second += bt.apply(2.0, g) == plare::label::second();
  CHECK(second / static_cast<double>(n) ==
        doctest::Approx(1.0 / (1.0 + std::exp(-1.0))).epsilon(0.02));
}

TEST_CASE("noisy labels are deterministic per pair stream") {
  const auto& ds = plare_test::point_mass_data();
  plare::noise_model m;
  m.temperature = 2.0;
  plare::noisy_teacher<return_oracle> t(return_oracle(plare::partial_return{}), m);
  plare::rng g(3);
  const auto pairs = plare::sample_uniform_pairs(ds, 500, 16, g);
  auto labels = [&](std::uint64_t seed) {
    std::vector<std::int8_t> out;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      auto r = plare::rng::stream(seed, i);
      out.push_back(t.label(seg(ds, pairs[i].first), seg(ds, pairs[i].second), r).value->code());
    }
    return out;
  };
  const auto a = labels(9);
  CHECK(a == labels(9));
  CHECK(a != labels(10));
  // pair 123 alone, asked out of order, gets the label it got in sequence
  auto r = plare::rng::stream(9, 123);
  CHECK(t.label(seg(ds, pairs[123].first), seg(ds, pairs[123].second), r).value->code() == a[123]);
}

TEST_CASE("bad noise settings and unreachable targets name the option") {
  plare::noise_model m;
  m.flip = 1.5;
  CHECK_THROWS_WITH_AS(
      plare::noisy_teacher<return_oracle>(return_oracle(plare::partial_return{}), m),
      doctest::Contains("invalid flip"), plare::config_error);
  const std::vector<double> d = {1, -2, 3, -4, 5, 6};
  CHECK_THROWS_WITH_AS(plare::calibrate_noise(d, 0.99, 0.0, 0.2),
                       doctest::Contains("invalid accuracy"), plare::config_error);
  CHECK_THROWS_WITH_AS(plare::calibrate_noise(d, 0.8, 1.5), doctest::Contains("invalid equal_rate"),
                       plare::config_error);
  CHECK_THROWS_AS(plare::calibrate_noise(std::vector<double>{}, 0.8, 0.1), plare::config_error);
}

TEST_CASE(
    "equal-label models: calibrated rates on held-out pairs, and where the equal labels fall") {
  const auto& ds = plare_test::point_mass_data();
  return_oracle oracle(plare::partial_return{});
  plare::rng g(78);
  const auto calib_pairs = plare::sample_uniform_pairs(ds, 20000, 16, g);
  const auto test_pairs = plare::sample_uniform_pairs(ds, 20000, 16, g);  // held out
  const auto diffs =
      plare::score_differences(oracle, ds, std::span<const plare::pair_ref>(calib_pairs));
  const auto held =
      plare::score_differences(oracle, ds, std::span<const plare::pair_ref>(test_pairs));
  std::vector<double> mags;
  for (double d : held) mags.push_back(std::abs(d));
  std::sort(mags.begin(), mags.end());
  const double median_gap = mags[mags.size() / 2];
  for (auto model : {plare::equal_label_model::gap, plare::equal_label_model::random,
                     plare::equal_label_model::mix}) {
    for (double equal : {0.0303, 0.1141, 0.3553}) {
      CAPTURE(plare::to_string(model));
      CAPTURE(equal);
      const auto m = plare::calibrate_noise(diffs, 0.7, equal, 0.0, 0.0, model);
      CHECK((model == plare::equal_label_model::gap) == (m.equal_probability == 0.0));
      CHECK((model == plare::equal_label_model::random) == (m.equal_threshold == 0.0));
      plare::noisy_teacher<return_oracle> noisy(oracle, m);
      const auto a = measure(noisy, test_pairs, 6);
      CHECK(std::abs(a.accuracy() - 0.7) < 0.02);
      CHECK(std::abs(a.equal_rate() - equal) < 0.02);
      // the share of equal labels on pairs with a large true gap (above the median): none for
      // gap, the equal rate for random, less than that for mix (its random part)
      plare::index big = 0, big_equal = 0;
      for (std::size_t i = 0; i < test_pairs.size(); ++i) {
        if (std::abs(held[i]) <= median_gap) continue;
        ++big;
        auto gi = plare::rng::stream(6, i);
        big_equal += m.apply(held[i], gi).is_equal();
      }
      const double share = static_cast<double>(big_equal) / static_cast<double>(big);
      if (model == plare::equal_label_model::gap) CHECK(share == 0.0);
      if (model == plare::equal_label_model::random) CHECK(std::abs(share - equal) < 0.02);
      if (model == plare::equal_label_model::mix) {
        CHECK(std::abs(share - m.equal_probability) < 0.02);
        CHECK(m.equal_probability < equal * 0.75);
        CHECK(m.equal_probability > equal * 0.4);
      }
    }
  }
  CHECK(plare::parse_equal_label_model("mix") == plare::equal_label_model::mix);
  CHECK_THROWS_WITH_AS(plare::parse_equal_label_model("never", "--equal-model"),
                       doctest::Contains("--equal-model"), plare::usage_error);
}

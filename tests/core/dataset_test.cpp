// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/concepts/segment.hpp>
#include <plare/core/segment.hpp>
#include <string>

#include "test_util.hpp"

TEST_CASE("dataset stores episodes contiguously") {
  auto ds = plare_test::ramp_dataset({5, 3, 4});
  CHECK(ds.episode_count() == 3);
  CHECK(ds.step_count() == 12);
  CHECK(ds.episode(1).begin == 5);
  CHECK(ds.episode(2).length == 4);
  CHECK(ds.observations()(1, 6) == 1.0);  // episode 1, t = 1
  CHECK(ds.success_rate() == doctest::Approx(2.0 / 3.0));
  CHECK(ds.episode_succeeded(0));
  CHECK_FALSE(ds.episode_succeeded(1));
}

TEST_CASE("segment_view maps into the dataset without copying") {
  static_assert(plare::Segment<plare::segment_view<float>>);
  static_assert(plare::Segment<plare::segment_view<double>>);
  static_assert(!plare::Segment<plare::segment_ref>);
  auto ds = plare_test::ramp_dataset({5, 8});
  plare::segment_view<double> s(ds, {1, 2, 4});
  CHECK(s.length() == 4);
  CHECK(s.observations().cols() == 4);
  CHECK(s.observations()(1, 0) == 2.0);
  CHECK(s.observations()(0, 3) == 1.0);
  CHECK(s.actions()(0, 1) == doctest::Approx(0.3));
  CHECK(s.rewards()(0, 3) == 5.0);
  CHECK(s.states()(0, 0) == 1002.0);
  CHECK(s.observations().data() == ds.observations().data() + (5 + 2) * 3);
}

TEST_CASE("segments outside their episode are rejected with the field named") {
  auto ds = plare_test::ramp_dataset({5, 8});
  auto message = [&](plare::segment_ref r) {
    try {
      plare::segment_view<double> s(ds, r);
    } catch (const plare::config_error& e) {
      return std::string(e.what()) + " |" + e.option();
    }
    return std::string("no error");
  };
  CHECK(message({0, 0, 6}).find("longer than its episode (5 steps)") != std::string::npos);
  CHECK(message({0, 0, 6}).find("|segment.length") != std::string::npos);
  CHECK(message({1, 5, 4}).find("|segment.start") != std::string::npos);
  CHECK(message({2, 0, 1}).find("|segment.episode") != std::string::npos);
  CHECK(message({1, 4, 4}) == "no error");
}

TEST_CASE("add_episode checks shapes and names the field") {
  plare::trajectory_dataset<float> ds(2, 1, 0, true);
  Eigen::MatrixXf obs(2, 3), act(1, 2);
  Eigen::VectorXf rew(3);
  Eigen::MatrixXd st(0, 3);
  obs.setZero();
  act.setZero();
  rew.setZero();
  std::vector<std::uint8_t> succ(3, 0);
  CHECK_THROWS_WITH_AS(ds.add_episode(obs, act, rew, st, succ), doctest::Contains("actions"),
                       plare::config_error);
  CHECK_THROWS_AS(plare::trajectory_dataset<float>(0, 1), plare::config_error);
}

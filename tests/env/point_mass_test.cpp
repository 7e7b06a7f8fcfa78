// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cmath>
#include <plare/env/point_mass.hpp>

static_assert(plare::Environment<plare::point_mass_env>);
static_assert(plare::StatefulEnvironment<plare::point_mass_env>);
static_assert(plare::RenderableEnvironment<plare::point_mass_env>);

namespace {
double success_rate(bool expert, int episodes, std::uint64_t seed) {
  plare::point_mass_env env;
  plare::rng g(seed);
  Eigen::VectorXd a(2);
  int ok = 0;
  for (int e = 0; e < episodes; ++e) {
    env.reset(g);
    bool success = false, done = false;
    while (!done) {
      if (expert)
        plare::point_mass_expert(env.observation(), a);
      else
        plare::point_mass_biased(env.observation(), a);
      auto r = env.step(a);
      success = success || r.success;
      done = r.done;
    }
    ok += success;
  }
  return ok / static_cast<double>(episodes);
}
}  // namespace

TEST_CASE("point-mass: the expert solves it, the biased policy mostly does not") {
  CHECK(success_rate(true, 200, 1) == 1.0);
  CHECK(success_rate(false, 200, 1) < 0.2);
}

TEST_CASE("point-mass: step moves by speed, clips the box, rewards distance") {
  plare::point_mass_env env;
  const std::vector<double> s = {0.98, 0.0, 0.0, 0.0, 0.0};
  env.restore_state(s);
  Eigen::Vector2d a(1.0, -0.5);
  auto r = env.step(a);
  CHECK(env.observation()[0] == 1.0);                      // clipped at the wall
  CHECK(env.observation()[1] == doctest::Approx(-0.025));  // 0.05 * -0.5
  CHECK(r.reward == doctest::Approx(1.0 - std::hypot(1.0, 0.025) / (2.0 * std::sqrt(2.0))));
  CHECK_FALSE(r.success);
  const std::vector<double> near = {0.03, 0.0, 0.0, 0.0, 0.0};
  env.restore_state(near);
  CHECK(env.step(Eigen::Vector2d(0.0, 0.0)).success);
  CHECK_THROWS_AS(env.step(Eigen::Vector3d(0, 0, 0)), plare::config_error);
}

TEST_CASE("point-mass: reset is seeded and keeps the goal away; state round-trips") {
  plare::point_mass_env a, b;
  plare::rng g1(5), g2(5);
  for (int i = 0; i < 50; ++i) {
    CHECK(a.reset(g1) == b.reset(g2));
    CHECK(a.distance() >= 0.5);
  }
  auto s = a.save_state();
  Eigen::Vector2d act(0.3, 0.7);
  a.step(act);
  const auto after = a.observation();
  a.restore_state(s);
  a.step(act);
  CHECK(a.observation() == after);
}

TEST_CASE("point-mass: render draws the goal and the point, top row first") {
  plare::point_mass_env env;
  const std::vector<double> s = {-0.5, 0.5, 0.5, -0.5, 0.0};
  env.restore_state(s);
  auto img = env.render(40, 40);
  REQUIRE(img.pixels.size() == 40u * 40u * 3u);
  const auto* point = img.at(10, 10);  // p = (-0.5, 0.5): upper left
  const auto* goal = img.at(30, 30);   // g = (0.5, -0.5): lower right
  CHECK(point[0] > 150);
  CHECK(point[1] < 100);
  CHECK(goal[1] > 150);
  CHECK(goal[0] < 100);
}

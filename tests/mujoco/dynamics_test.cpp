// SPDX-License-Identifier: MIT
// Checks that the dynamics are right without the original to compare against (issue 5).
#include <doctest/doctest.h>

#include <cmath>

#include "test_helpers.hpp"

using plare::mujoco::drawer_open_env;
using plare_test::dist;

namespace {
drawer_open_env fixed_start_env() {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  return drawer_open_env(c);
}
}  // namespace

TEST_CASE("dynamics: in free space the hand follows the mocap at full speed with <= 1 cm lag") {
  auto env = fixed_start_env();
  plare::rng g(1);
  env.reset(g);
  double worst = 0, moved = 0;
  // full speed along +x, then -y and +z together (0.8 m/s per axis), then -x
  const Eigen::Vector4d legs[3] = {{1, 0, 0, -1}, {0, -1, 1, -1}, {-1, 0, 0, -1}};
  for (const auto& a : legs) {
    const auto start = env.hand_position();
    for (int t = 0; t < 15; ++t) {
      env.step(a);
      if (t >= 3) worst = std::max(worst, dist(env.hand_position(), env.mocap_position()));
    }
    moved = std::max(moved, dist(start, env.hand_position()));
  }
  MESSAGE("worst hand-mocap lag at full speed: " << worst * 100 << " cm");
  CHECK(worst <= 0.01);
  CHECK(worst > 0.0);   // a weld, not a teleport
  CHECK(moved > 0.13);  // 15 steps at 1 cm per step and axis
  // and it settles onto the mocap when the mocap stops
  const Eigen::Vector4d stop(0, 0, 0, -1);
  for (int t = 0; t < 20; ++t) env.step(stop);
  CHECK(dist(env.hand_position(), env.mocap_position()) < 0.002);
}

TEST_CASE("dynamics: the mocap moves 1 cm per unit action and stays inside the hand bounds") {
  auto env = fixed_start_env();
  plare::rng g(1);
  env.reset(g);
  const auto m0 = env.mocap_position();
  env.step(Eigen::Vector4d(0.5, -0.25, 1.0, 0));
  const auto m1 = env.mocap_position();
  CHECK(m1[0] - m0[0] == doctest::Approx(0.005));
  CHECK(m1[1] - m0[1] == doctest::Approx(-0.0025));
  CHECK(m1[2] - m0[2] == doctest::Approx(0.01));
  env.step(Eigen::Vector4d(7, 0, 0, 0));  // clipped to 1
  CHECK(env.mocap_position()[0] - m1[0] == doctest::Approx(0.01));
  for (int t = 0; t < 120; ++t) env.step(Eigen::Vector4d(-1, 1, -1, 0));
  const auto m = env.mocap_position();
  CHECK(m[0] == -0.5);
  CHECK(m[1] == 1.0);
  CHECK(m[2] == 0.05);
}

TEST_CASE("dynamics: the gripper closes in about 15 steps and opens again") {
  auto env = fixed_start_env();
  plare::rng g(2);
  env.reset(g);
  CHECK(env.gripper_opening() == doctest::Approx(1.0));
  const Eigen::Vector4d close(0, 0, 0, 1), open(0, 0, 0, -1);
  std::vector<double> opening;
  for (int t = 0; t < 40; ++t) {
    env.step(close);
    opening.push_back(env.gripper_opening());
  }
  const double closed = opening.back();
  // closed on nothing: (0.1 - 0.04 - 0.03) / 0.1 = 0.3 (tasks.md 1.5)
  CHECK(closed == doctest::Approx(0.3).epsilon(0.03));
  int steps = 0;
  while (steps < 40 && opening[static_cast<std::size_t>(steps)] > closed + 0.05 * (1.0 - closed))
    ++steps;
  MESSAGE("gripper 95% closed after " << steps + 1 << " steps");
  CHECK(steps + 1 >= 10);
  CHECK(steps + 1 <= 20);
  for (int t = 0; t < 25; ++t) env.step(open);
  CHECK(env.gripper_opening() > 0.95);
}

TEST_CASE("dynamics: the expert pulls the drawer to its stop within 150 steps") {
  drawer_open_env env;
  plare::rng g(77);
  Eigen::Vector4d a;
  for (int e = 0; e < 8; ++e) {
    env.reset(g);
    int first = -1;
    double deepest = 0;
    for (int t = 0; t < 150 && first < 0; ++t) {
      plare::mujoco::drawer_open_expert(env.observation(), a);
      if (env.step(a).success) first = t + 1;
      deepest = std::min(deepest, env.task().opening(env.data()));
    }
    CAPTURE(e);
    CHECK(first > 0);
    CHECK(deepest <= -0.16);
    CHECK(deepest > -0.17);  // the stop holds against the arm (only slightly past, soft limit)
  }
}

TEST_CASE("dynamics: a closed gripper holds the handle and the drawer follows the hand") {
  auto env = fixed_start_env();
  plare::rng g(4);
  env.reset(g);
  const auto& o = env.full_observation();
  const double x0 = o[4], bar_y = o[5] + 0.01, bar_z = o[6];
  // the closed gap is centred 5 mm towards +y of the hand (tasks.md 2.2)
  const std::array<double, 3> grasp{x0, bar_y - 0.005, bar_z};
  for (int t = 0; t < 60; ++t)
    plare_test::move_towards(env, {grasp[0], grasp[1], grasp[2] + 0.15}, -1);
  for (int t = 0; t < 40; ++t) plare_test::move_towards(env, grasp, -1, 10);
  CHECK(dist(env.hand_position(), grasp) < 0.01);
  CHECK(std::abs(env.task().opening(env.data())) < 0.005);
  for (int t = 0; t < 20; ++t) plare_test::move_towards(env, grasp, 1, 10);
  // the 1.8 cm bar fills the smallest gap the fingers close to (tasks.md 2.2): closed on it
  CHECK(env.gripper_opening() < 0.32);
  // pull 8 cm towards the robot, then push 4 cm back: the drawer moves with the hand both ways
  const double q0 = env.task().opening(env.data()), y0 = env.hand_position()[1];
  for (int t = 0; t < 30; ++t)
    plare_test::move_towards(env, {grasp[0], grasp[1] - 0.08, grasp[2]}, 1, 10);
  const double q1 = env.task().opening(env.data()), y1 = env.hand_position()[1];
  CHECK(q1 - q0 == doctest::Approx(y1 - y0).epsilon(0.1));
  CHECK(q1 - q0 < -0.07);
  for (int t = 0; t < 30; ++t)
    plare_test::move_towards(env, {grasp[0], grasp[1] - 0.04, grasp[2]}, 1, 10);
  const double q2 = env.task().opening(env.data()), y2 = env.hand_position()[1];
  CHECK(q2 - q1 == doctest::Approx(y2 - y1).epsilon(0.15));
  CHECK(q2 - q1 > 0.03);
  // lifting a little keeps the grip (the drawer cannot rise, the bar stays between the pads)
  for (int t = 0; t < 10; ++t)
    plare_test::move_towards(env, {grasp[0], grasp[1] - 0.04, grasp[2] + 0.01}, 1, 10);
  CHECK(env.gripper_opening() < 0.32);
  CHECK(std::abs(env.hand_position()[1] - (bar_y - 0.005 + q2)) < 0.01);
}

// SPDX-License-Identifier: MIT
// Shared helpers of the MuJoCo tests.
#pragma once

#include <array>
#include <cmath>
#include <plare/mujoco/drawer_open.hpp>

namespace plare_test {

inline double dist(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

/// One P-controlled step of the hand towards `target` with gripper command `grip`.
inline plare::step_result move_towards(plare::mujoco::drawer_open_env& env,
                                       const std::array<double, 3>& target, double grip,
                                       double gain = 25.0) {
  const auto h = env.hand_position();
  Eigen::Vector4d a;
  for (int i = 0; i < 3; ++i) a[i] = std::clamp(gain * (target[i] - h[i]), -1.0, 1.0);
  a[3] = grip;
  return env.step(a);
}

/// Success rate of the expert (or of uniform random actions) over `episodes` seeded episodes.
inline double success_rate(bool expert, int episodes, std::uint64_t seed) {
  plare::mujoco::drawer_open_env env;
  plare::rng g(seed);
  Eigen::Vector4d a;
  int ok = 0;
  for (int e = 0; e < episodes; ++e) {
    env.reset(g);
    bool success = false, done = false;
    while (!done) {
      if (expert)
        plare::mujoco::drawer_open_expert(env.observation(), a);
      else
        for (int i = 0; i < 4; ++i) a[i] = plare::uniform(g, -1.0, 1.0);
      const auto r = env.step(a);
      success = success || r.success;
      done = r.done;
    }
    ok += success;
  }
  return ok / static_cast<double>(episodes);
}

}  // namespace plare_test

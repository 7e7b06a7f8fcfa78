// SPDX-License-Identifier: MIT
// Helpers of the door-open and plate-slide tests, generic over the Sawyer task.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <plare/mujoco/sawyer.hpp>

namespace plare_test {

/// tasks.md 1.6's tolerance (long tail, value 0.1 at one margin), written out again here so the
/// tests do not trust the library's version.
inline double tol_by_hand(double x, double lo, double hi, double margin) {
  if (lo <= x && x <= hi) return 1.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  return 1.0 / (1.0 + 9.0 * d * d);
}
inline double hamacher_by_hand(double a, double b) { return a + b - a * b > 0 ? a * b / (a + b - a * b) : 0.0; }

/// Episodes per success-rate check: 20 for CI, PLARE_MUJOCO_EPISODES=100 for the figures.
inline int episode_count() {
  const char* n = std::getenv("PLARE_MUJOCO_EPISODES");
  return n ? std::max(1, std::atoi(n)) : 20;
}

/// One P-controlled step of the hand towards `target` with gripper command `grip`.
template <class Env>
plare::step_result steer(Env& env, const std::array<double, 3>& target, double grip, double gain = 25.0) {
  const auto h = env.hand_position();
  Eigen::Vector4d a;
  for (int i = 0; i < 3; ++i) a[i] = std::clamp(gain * (target[i] - h[i]), -1.0, 1.0);
  a[3] = grip;
  return env.step(a);
}

/// Episode success rate of `policy` (obs -> action; nullptr: uniform random actions) over
/// `episodes` seeded episodes of 250 steps with the default randomisation.
template <class Env, class Policy>
double success_rate(Policy policy, int episodes, std::uint64_t seed) {
  Env env;
  plare::rng g(seed);
  Eigen::Vector4d a;
  int ok = 0;
  for (int e = 0; e < episodes; ++e) {
    env.reset(g);
    bool success = false, done = false;
    while (!done) {
      if constexpr (std::is_same_v<Policy, std::nullptr_t>) {
        for (int i = 0; i < 4; ++i) a[i] = plare::uniform(g, -1.0, 1.0);
      } else {
        policy(env.observation(), a);
      }
      const auto r = env.step(a);
      success = success || r.success;
      done = r.done;
    }
    ok += success;
  }
  return ok / static_cast<double>(episodes);
}

}  // namespace plare_test

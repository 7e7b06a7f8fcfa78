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
inline double hamacher_by_hand(double a, double b) {
  return a + b - a * b > 0 ? a * b / (a + b - a * b) : 0.0;
}

/// Episodes per success-rate check: 20 for CI, PLARE_MUJOCO_EPISODES=100 for the figures.
inline int episode_count() {
  const char* n = std::getenv("PLARE_MUJOCO_EPISODES");
  return n ? std::max(1, std::atoi(n)) : 20;
}

/// One P-controlled step of the hand towards `target` with gripper command `grip`.
template <class Env>
plare::step_result steer(Env& env, const std::array<double, 3>& target, double grip,
                         double gain = 25.0) {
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

namespace plare_test {

/// Mean absolute colour difference of two frames over the image box of the world box [lo, hi],
/// projected through the fixed camera `plr_corner` (pinhole, fovy of the model); nullopt-free:
/// the caller renders. Used to check that a task's progress shows where it should.
template <class Env>
double region_change(const Env& env, const plare::rgb_image& a, const plare::rgb_image& b,
                     const std::array<double, 3>& lo, const std::array<double, 3>& hi) {
  const int cam = mj_name2id(env.model(), mjOBJ_CAMERA, "plr_corner");
  const mjData* d = env.data();
  const double* pos = d->cam_xpos + 3 * cam;
  const double* R = d->cam_xmat + 9 * cam;  // columns: camera right, up, backwards
  const int w = a.width, h = a.height;
  const double f = 0.5 * h / std::tan(env.model()->cam_fovy[cam] * M_PI / 360.0);
  double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
  for (int k = 0; k < 8; ++k) {
    const double p[3] = {(k & 1 ? hi[0] : lo[0]) - pos[0], (k & 2 ? hi[1] : lo[1]) - pos[1],
                         (k & 4 ? hi[2] : lo[2]) - pos[2]};
    const double xc = p[0] * R[0] + p[1] * R[3] + p[2] * R[6];
    const double yc = p[0] * R[1] + p[1] * R[4] + p[2] * R[7];
    const double zc = p[0] * R[2] + p[1] * R[5] + p[2] * R[8];
    const double u = 0.5 * w + f * xc / -zc, v = 0.5 * h - f * yc / -zc;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  auto clip = [](double x, int n) { return std::clamp(static_cast<int>(x), 0, n - 1); };
  double s = 0;
  int n = 0;
  for (int v = clip(v0, h); v <= clip(v1, h); ++v)
    for (int u = clip(u0, w); u <= clip(u1, w); ++u, ++n)
      for (int c = 0; c < 3; ++c) s += std::abs(int(a.at(u, v)[c]) - int(b.at(u, v)[c]));
  return n ? s / (3.0 * n) : 0.0;
}

}  // namespace plare_test

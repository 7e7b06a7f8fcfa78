// SPDX-License-Identifier: MIT
/// @file env/point_mass.hpp
/// @brief A 2-D point-mass reaching task in plain C++: fast, real, deterministic. It drives the
///        quickstart and gives every test a real environment without MuJoCo.
///
/// The point p lives in the box [-1, 1]^2 and is pushed by bounded velocity actions,
/// p <- clip(p + speed * clip(a, -1, 1)). A goal g is drawn at reset at least `min_goal_distance`
/// from the start. Observation (4): [p_x, p_y, g_x, g_y]. Dense reward: 1 - |p - g| / (2 sqrt 2)
/// (in [0, 1], larger is better). Success: |p - g| <= success_radius.
/// Scripted policies: `expert` heads straight for the goal at full speed; `biased` heads at the
/// goal rotated by `bias_angle` (80 degrees by default): it circles in slowly and mostly fails
/// within the horizon, the "wrong but plausible" behaviour that preference data must tell apart.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plare/concepts/environment.hpp"
#include "plare/env/any_environment.hpp"
#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE

/// Settings of the point-mass task.
struct point_mass_config {
  index episode_length = 50;
  double speed = 0.05;  ///< distance per step at |a| = 1
  double success_radius = 0.05;
  double min_goal_distance = 0.5;  ///< start-to-goal distance at reset, at least
  void validate() const {
    detail::require(episode_length > 0, "episode_length",
                    "must be positive, got " + std::to_string(episode_length));
    detail::require(speed > 0, "speed", "must be positive");
    detail::require(success_radius > 0, "success_radius", "must be positive");
    detail::require(min_goal_distance >= 0 && min_goal_distance < 2.0, "min_goal_distance",
                    "must be in [0, 2)");
  }
};

/// The point-mass environment; models `Environment`, `StatefulEnvironment` and
/// `RenderableEnvironment`.
class point_mass_env {
 public:
  using environment_concept = environment_tag;
  static constexpr index obs_dim = 4;
  static constexpr index act_dim = 2;

  explicit point_mass_env(point_mass_config cfg = {}) : cfg_(cfg) {
    cfg_.validate();
    obs_.setZero(obs_dim);
  }

  const point_mass_config& config() const noexcept { return cfg_; }
  index observation_dim() const noexcept { return obs_dim; }
  index action_dim() const noexcept { return act_dim; }
  index max_episode_steps() const noexcept { return cfg_.episode_length; }

  const vector<double>& reset(rng& g) {
    do {
      p_ = {uniform(g, -0.9, 0.9), uniform(g, -0.9, 0.9)};
      goal_ = {uniform(g, -0.9, 0.9), uniform(g, -0.9, 0.9)};
    } while (std::hypot(p_[0] - goal_[0], p_[1] - goal_[1]) < cfg_.min_goal_distance);
    t_ = 0;
    write_obs();
    return obs_;
  }

  step_result step(const_vector_ref<double> a) {
    if (a.size() != act_dim)
      throw usage_error("action",
                        "point-mass actions have 2 components, got " + std::to_string(a.size()));
    for (int i = 0; i < 2; ++i) {
      const double ai = std::isfinite(a[i]) ? std::clamp(a[i], -1.0, 1.0) : 0.0;
      p_[i] = std::clamp(p_[i] + cfg_.speed * ai, -1.0, 1.0);
    }
    ++t_;
    write_obs();
    const double d = distance();
    return {reward_at(d), d <= cfg_.success_radius, t_ >= cfg_.episode_length};
  }

  const vector<double>& observation() const noexcept { return obs_; }
  double distance() const noexcept { return std::hypot(p_[0] - goal_[0], p_[1] - goal_[1]); }
  static double reward_at(double distance) noexcept {
    return 1.0 - distance / (2.0 * std::sqrt(2.0));
  }

  // --- StatefulEnvironment: [p_x, p_y, g_x, g_y, t]
  index state_dim() const noexcept { return 5; }
  std::vector<double> save_state() const {
    return {p_[0], p_[1], goal_[0], goal_[1], static_cast<double>(t_)};
  }
  void restore_state(std::span<const double> s) {
    if (s.size() != 5)
      throw usage_error("state",
                        "point-mass states have 5 values, got " + std::to_string(s.size()));
    p_ = {s[0], s[1]};
    goal_ = {s[2], s[3]};
    t_ = static_cast<index>(s[4]);
    write_obs();
  }

  // --- RenderableEnvironment: a top view, goal as a green disc, point as a red disc.
  /// One camera, "top" (also the empty name).
  std::vector<std::string> cameras() const { return {"top"}; }
  rgb_image render(int width, int height, std::string_view camera) const {
    if (!camera.empty() && camera != "top")
      throw usage_error("camera",
                        "unknown camera '" + std::string(camera) + "' (point-mass has: top)");
    return render(width, height);
  }
  rgb_image render(int width, int height) const {
    if (width <= 0 || height <= 0)
      throw usage_error("render size",
                        std::to_string(width) + "x" + std::to_string(height) + " is not positive");
    rgb_image img(width, height, 235);
    auto disc = [&](const std::array<double, 2>& c, double radius, std::uint8_t r, std::uint8_t gr,
                    std::uint8_t b) {
      const double cx = (c[0] + 1.0) * 0.5 * width, cy = (1.0 - c[1]) * 0.5 * height;  // +y is up
      const double rad = radius * 0.5 * std::min(width, height);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
          if (std::hypot(x + 0.5 - cx, y + 0.5 - cy) <= rad) {
            auto* px = img.at(x, y);
            px[0] = r, px[1] = gr, px[2] = b;
          }
    };
    disc(goal_, std::max(cfg_.success_radius, 0.04), 40, 170, 60);
    disc(p_, 0.06, 210, 40, 40);
    return img;
  }

 private:
  void write_obs() { obs_ << p_[0], p_[1], goal_[0], goal_[1]; }

  point_mass_config cfg_;
  std::array<double, 2> p_{0, 0}, goal_{0, 0};
  index t_ = 0;
  vector<double> obs_;
};

/// The expert: full speed straight at the goal (proportional inside the last step).
inline void point_mass_expert(const_vector_ref<double> obs, vector_ref<double> action,
                              double speed = 0.05) {
  for (int i = 0; i < 2; ++i) action[i] = std::clamp((obs[2 + i] - obs[i]) / speed, -1.0, 1.0);
}

/// The biased policy: the expert's direction rotated by `angle` radians, at full speed.
inline void point_mass_biased(const_vector_ref<double> obs, vector_ref<double> action,
                              double angle = 1.3962634015954636) {
  const double dx = obs[2] - obs[0], dy = obs[3] - obs[1];
  const double n = std::max(std::hypot(dx, dy), 1e-12);
  const double c = std::cos(angle), s = std::sin(angle);
  action[0] = std::clamp((c * dx - s * dy) / n, -1.0, 1.0);
  action[1] = std::clamp((s * dx + c * dy) / n, -1.0, 1.0);
}

/// Registers "point-mass" (scripted policies "expert" and "biased") in `registry`.
inline void register_point_mass(task_registry& registry) {
  task_info t;
  t.name = "point-mass";
  t.description = "move the red dot onto the green goal";
  t.make_environment = [](const task_options& o) {
    point_mass_config c;
    if (o.episode_length > 0) c.episode_length = o.episode_length;
    return any_environment(point_mass_env(c));
  };
  t.policies["expert"] = [](const any_environment&) {
    return scripted_policy{
        [](const_vector_ref<double> o, vector_ref<double> a) { point_mass_expert(o, a); }};
  };
  t.policies["biased"] = [](const any_environment&) {
    return scripted_policy{
        [](const_vector_ref<double> o, vector_ref<double> a) { point_mass_biased(o, a); }};
  };
  t.default_noise = 0.3;
  t.default_epsilon = 0.0;
  t.default_mix = {{"expert", 0.5}, {"biased", 0.5}};
  registry.add(std::move(t));
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file mujoco/drawer_open.hpp
/// @brief drawer-open (tasks.md 3.1) on the Sawyer base: the task, its environment type
///        `drawer_open_env`, and the scripted expert of tasks.md 4.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error \
    "plare/mujoco/drawer_open.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"
#include "plare/mujoco/assets.hpp"
#include "plare/mujoco/reward.hpp"
#include "plare/mujoco/sawyer.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// drawer-open: pull the drawer (case at (x0, 0.9, 0), x0 ~ U[-0.1, 0.1]) to its stop.
///
/// Object o = drawer position + (0, -0.16, 0) = (x0, 0.73 + q, 0.09), quaternion (w, x, y, z) of
/// the drawer body; goal g = (x0, 0.54, 0.09). Success: |o - g| <= 0.03, i.e. q <= -0.16, the
/// drawer at its stop (plus `success_epsilon` = 1e-9 so that exactly q = -0.16 counts whatever
/// the rounding, as tasks.md 3.1 asks). Reward (MetaWorld v2, max 10): 5 (C + O) with
/// O = tol(|o - g|, [0, 0.02], 0.2) and C = tol(|S(o - h)|, [0, 0.01], |S(h0 - init_tcp)|),
/// S = diag(3, 3, 1), h0 = (x0, 0.74, 0.09), h the hand body position.
struct drawer_open_task {
  static constexpr const char* name = "drawer-open";
  static constexpr const char* description = "open the drawer";
  static constexpr std::size_t random_dim = 1;  ///< x0
  static constexpr double success_epsilon = 1e-9;

  std::string model_xml() const { return sawyer_model_xml("plare_drawer_open", drawer_xml); }

  void bind(const mjModel* m) {
    case_body_ = require_id(m, mjOBJ_BODY, "plr_drawer_case");
    drawer_body_ = require_id(m, mjOBJ_BODY, "plr_drawer");
    goal_site_ = require_id(m, mjOBJ_SITE, "plr_goal");
    const int j = require_id(m, mjOBJ_JOINT, "plr_drawer_slide");
    slide_qpos_ = m->jnt_qposadr[j];
    slide_dof_ = m->jnt_dofadr[j];
    case_y_ = m->body_pos[3 * case_body_ + 1];
    case_z_ = m->body_pos[3 * case_body_ + 2];
  }

  void reset(mjModel* m, mjData* d, rng& g) {
    const double x0 = uniform(g, -0.1, 0.1);
    apply_random_values(m, &x0);
    d->qpos[slide_qpos_] = 0.0;
    d->qvel[slide_dof_] = 0.0;
  }
  void random_values(double* out) const { out[0] = x0_; }
  void apply_random_values(mjModel* m, const double* in) {
    x0_ = in[0];
    m->body_pos[3 * case_body_ + 0] = x0_;
    m->body_pos[3 * case_body_ + 1] = case_y_;
    m->body_pos[3 * case_body_ + 2] = case_z_;
    const auto g = goal();
    for (int i = 0; i < 3; ++i) m->site_pos[3 * goal_site_ + i] = g[i];
  }

  void object(const mjModel*, const mjData* d, double* pos, double* quat) const {
    const mjtNum* x = d->xpos + 3 * drawer_body_;
    pos[0] = x[0];
    pos[1] = x[1] - 0.16;
    pos[2] = x[2];
    const mjtNum* q = d->xquat + 4 * drawer_body_;
    for (int i = 0; i < 4; ++i) quat[i] = q[i];
  }
  std::array<double, 3> goal() const { return {x0_, 0.54, 0.09}; }
  double drawer_x() const noexcept { return x0_; }
  /// Slide position q in [-0.16, 0] (0 closed, -0.16 at the stop), from `d`.
  double opening(const mjData* d) const noexcept { return d->qpos[slide_qpos_]; }
  int slide_qpos() const noexcept { return slide_qpos_; }
  int slide_dof() const noexcept { return slide_dof_; }

  task_evaluation evaluate(const sawyer_frame& f) const {
    const auto& o = f.object;
    const auto& g = f.goal;
    const double to_target = detail::norm3(o[0] - g[0], o[1] - g[1], o[2] - g[2]);
    const double opened = tolerance(to_target, 0.0, 0.02, 0.2);
    const std::array<double, 3> h0{g[0], g[1] + 0.2, g[2]};
    const double margin = detail::norm3(3 * (h0[0] - f.init_tcp[0]), 3 * (h0[1] - f.init_tcp[1]),
                                        h0[2] - f.init_tcp[2]);
    const double reach =
        detail::norm3(3 * (o[0] - f.hand[0]), 3 * (o[1] - f.hand[1]), o[2] - f.hand[2]);
    const double caging = tolerance(reach, 0.0, 0.01, margin);
    return {5.0 * (caging + opened), to_target <= 0.03 + success_epsilon};
  }

 private:
  int case_body_ = -1, drawer_body_ = -1, goal_site_ = -1, slide_qpos_ = -1, slide_dof_ = -1;
  double case_y_ = 0.9, case_z_ = 0.0;
  double x0_ = 0.0;
};

using drawer_open_env = sawyer_env<drawer_open_task>;

/// The scripted drawer-open expert (tasks.md 4), stateless, gripper always open (-1). Reads the
/// hand (obs 0..2) and the object (obs 4..6); works on the 35- and the 39-dim observation.
/// Let d = o + (0, 0, -0.02): above the handle first (target d + (0, 0, 0.3), gain 4), then down
/// (target d, gain 4), then pull 6 cm past it towards the robot with gain 50, which saturates:
/// the mocap runs ahead 1 cm per step and the far finger hooks the bar.
inline void drawer_open_expert(const_vector_ref<double> obs, vector_ref<double> action) {
  const double hx = obs[0], hy = obs[1], hz = obs[2];
  const double dx = obs[4], dy = obs[5], dz = obs[6] - 0.02;
  double tx = dx, ty = dy, tz = dz, p = 4.0;
  if (std::hypot(hx - dx, hy - dy) > 0.06) {
    tz = dz + 0.3;
  } else if (std::abs(hz - dz) > 0.04) {
    // descend onto the handle
  } else {
    ty = dy - 0.06;
    p = 50.0;
  }
  action[0] = std::clamp(p * (tx - hx), -1.0, 1.0);
  action[1] = std::clamp(p * (ty - hy), -1.0, 1.0);
  action[2] = std::clamp(p * (tz - hz), -1.0, 1.0);
  action[3] = -1.0;
}

/// A plausible but wrong behaviour for preference data: the expert's approach, then it hovers
/// at the handle instead of pulling (the drawer stays closed).
inline void drawer_open_reach(const_vector_ref<double> obs, vector_ref<double> action) {
  drawer_open_expert(obs, action);
  const double hx = obs[0], hy = obs[1], hz = obs[2];
  const double dx = obs[4], dy = obs[5], dz = obs[6] - 0.02;
  if (std::hypot(hx - dx, hy - dy) <= 0.06 && std::abs(hz - dz) <= 0.04) {
    action[0] = std::clamp(4.0 * (dx - hx), -1.0, 1.0);
    action[1] = std::clamp(4.0 * (dy - hy), -1.0, 1.0);
    action[2] = std::clamp(4.0 * (dz - hz), -1.0, 1.0);
  }
}

/// Another plausible failure, the wrong way: the expert's approach, then it pulls the handle up
/// (+z, gain 50) instead of out; up 4 cm the expert's descent takes over again, so it bobs at
/// the handle and the drawer stays closed. Not the expert negated: the approach is the
/// expert's, only the pull's direction differs.
inline void drawer_open_lift(const_vector_ref<double> obs, vector_ref<double> action) {
  drawer_open_expert(obs, action);
  const double hx = obs[0], hy = obs[1], hz = obs[2];
  const double dx = obs[4], dy = obs[5], dz = obs[6] - 0.02;
  if (std::hypot(hx - dx, hy - dy) <= 0.06 && std::abs(hz - dz) <= 0.04) {
    action[0] = std::clamp(4.0 * (dx - hx), -1.0, 1.0);
    action[1] = std::clamp(4.0 * (dy - hy), -1.0, 1.0);
    action[2] = std::clamp(50.0 * (dz + 0.1 - hz), -1.0, 1.0);
  }
}

}  // namespace mujoco
PLARE_END_NAMESPACE

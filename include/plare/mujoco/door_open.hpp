// SPDX-License-Identifier: MIT
/// @file mujoco/door_open.hpp
/// @brief door-open (tasks.md 3.2) on the Sawyer base: a safe whose door swings open on a
///        vertical hinge; the task, its environment type `door_open_env`, the scripted expert of
///        tasks.md 4 and behaviour policies for preference data, and its MJCF (our own,
///        primitives only, names prefixed `plr_`).
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error \
    "plare/mujoco/door_open.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string>
#include <string_view>

#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"
#include "plare/env/any_environment.hpp"
#include "plare/mujoco/assets.hpp"
#include "plare/mujoco/reward.hpp"
#include "plare/mujoco/sawyer.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The safe of door-open (tasks.md 3.2): static body `plr_safe` at (x0, y0, 0.15) (set per
/// episode), 44 x 21 x 30 cm, open at the front (-y), which the door closes. The door
/// `plr_door` (36 x 2 x 24.6 cm panel plus handle, density 1000: 2.23 kg, Izz about the hinge
/// ~0.15 kg m^2) hangs on the hinge `plr_door_hinge` (axis +z through safe (-0.185, -0.1),
/// range [-2, 0], damping 2, armature 0.001); negative angles open it, the free (+x) edge
/// swinging towards the robot. The handle's grip bar runs along x, 12 cm in front of the panel,
/// out past the free edge. Site `plr_handle_point` at door (0.380, -0.112, 0) is the handle's
/// reference point (the centre of mass of MetaWorld's handle mesh, tasks.md 3.2), the object of
/// the observation. Like the drawer's, the hinge limit is stiffer than MuJoCo's default, so that
/// the arm cannot force the door past -2 rad.
inline constexpr std::string_view door_xml = R"(
    <body name="plr_safe" pos="0 0.9 0.15">
      <geom name="plr_safe_side_l" class="plr_object" type="box" pos="-0.204 0 0" size="0.016 0.106 0.15" rgba="0.32 0.34 0.38 1"/>
      <geom name="plr_safe_side_r" class="plr_object" type="box" pos="0.204 0 0" size="0.016 0.106 0.15" rgba="0.32 0.34 0.38 1"/>
      <geom name="plr_safe_top" class="plr_object" type="box" pos="0 0 0.138" size="0.188 0.106 0.012" rgba="0.36 0.38 0.42 1"/>
      <geom name="plr_safe_bottom" class="plr_object" type="box" pos="0 0 -0.138" size="0.189 0.106 0.012" rgba="0.30 0.32 0.36 1"/>
      <geom name="plr_safe_back" class="plr_object" type="box" pos="0 0.094 0" size="0.188 0.012 0.126" rgba="0.22 0.23 0.26 1"/>
      <body name="plr_door" pos="-0.185 -0.1 0">
        <joint name="plr_door_hinge" type="hinge" axis="0 0 1" range="-2 0" damping="2" armature="0.001" limited="true"
               solreflimit="0.005 1" solimplimit="0.99 0.999 0.001"/>
        <geom name="plr_door_panel" class="plr_object" type="box" pos="0.185 0 0" size="0.18 0.01 0.123" rgba="0.78 0.62 0.22 1"/>
        <geom name="plr_door_handle_base" class="plr_object" type="cylinder" fromto="0.325 0.006 0 0.325 -0.018 0" size="0.028" rgba="0.15 0.15 0.16 1"/>
        <geom name="plr_door_handle_stem" class="plr_object" type="cylinder" fromto="0.325 -0.018 0 0.325 -0.112 0" size="0.013" rgba="0.15 0.15 0.16 1"/>
        <geom name="plr_door_handle_bar" class="plr_object" type="cylinder" fromto="0.306 -0.12 0 0.456 -0.12 0" size="0.019" rgba="0.15 0.15 0.16 1"/>
        <geom name="plr_door_handle_sleeve" class="plr_object" type="cylinder" fromto="0.341 -0.12 0 0.449 -0.12 0" size="0.023" rgba="0.55 0.10 0.10 1"/>
        <site name="plr_handle_point" pos="0.38 -0.112 0" size="0.01" rgba="0.1 0.8 0.1 1" group="3"/>
      </body>
    </body>
    <site name="plr_goal" pos="-0.3 0.45 0.15" size="0.02" rgba="0.1 0.8 0.1 1" group="3"/>
)";

/// door-open: swing the safe's door open (safe at (x0, y0, 0.15), x0 ~ U[0, 0.1],
/// y0 ~ U[0.85, 0.95]).
///
/// Object o = the handle reference point, hinge + Rz(theta) (0.380, -0.112) (at theta = 0:
/// (x0 + 0.195, y0 - 0.212, 0.15)); quaternion (x, y, z, w) of the door body, Rz(theta) (the
/// reference's constant mesh-frame offset is implementation-defined, tasks.md 3.2, so we keep
/// none). Goal g = (x0 - 0.3, y0 - 0.45, 0.15). Success: |o_x - g_x| <= 0.08, only x; that is
/// theta in [-1.799, -1.373] rad, a window: the door at its -2 rad limit does not count.
/// Reward (MetaWorld v2, max 10): 2 H(ready, G) + 8 opened, 10 on success, with
/// G = (a3 + 1) / 2 (closing the gripper), ready = H(above, in_place) (a funnel that keeps the hand
/// high far from the handle, then the hand 3 cm behind and 1 cm below the handle point), and
/// opened = 0.2 [theta < -pi/90] + 0.8 tol(2 pi/3 - |theta|, [0, 0.5], pi/3).
struct door_open_task {
  static constexpr const char* name = "door-open";
  static constexpr const char* description = "open the door of the safe";
  static constexpr std::size_t random_dim = 2;  ///< x0, y0
  static constexpr double success_window = 0.08;

  std::string model_xml() const { return sawyer_model_xml("plare_door_open", door_xml); }

  void bind(const mjModel* m) {
    safe_body_ = require_id(m, mjOBJ_BODY, "plr_safe");
    door_body_ = require_id(m, mjOBJ_BODY, "plr_door");
    handle_site_ = require_id(m, mjOBJ_SITE, "plr_handle_point");
    goal_site_ = require_id(m, mjOBJ_SITE, "plr_goal");
    const int j = require_id(m, mjOBJ_JOINT, "plr_door_hinge");
    hinge_qpos_ = m->jnt_qposadr[j];
    hinge_dof_ = m->jnt_dofadr[j];
    safe_z_ = m->body_pos[3 * safe_body_ + 2];
  }

  void reset(mjModel* m, mjData* d, rng& g) {
    const double xy[2] = {uniform(g, 0.0, 0.1), uniform(g, 0.85, 0.95)};
    apply_random_values(m, xy);
    d->qpos[hinge_qpos_] = 0.0;
    d->qvel[hinge_dof_] = 0.0;
  }
  void random_values(double* out) const { out[0] = x0_, out[1] = y0_; }
  void apply_random_values(mjModel* m, const double* in) {
    x0_ = in[0], y0_ = in[1];
    m->body_pos[3 * safe_body_ + 0] = x0_;
    m->body_pos[3 * safe_body_ + 1] = y0_;
    m->body_pos[3 * safe_body_ + 2] = safe_z_;
    const auto g = goal();
    for (int i = 0; i < 3; ++i) m->site_pos[3 * goal_site_ + i] = g[i];
  }

  void object(const mjModel*, const mjData* d, double* pos, double* quat) const {
    const mjtNum* x = d->site_xpos + 3 * handle_site_;
    for (int i = 0; i < 3; ++i) pos[i] = x[i];
    const mjtNum* q = d->xquat + 4 * door_body_;  // MuJoCo: w first
    quat[0] = q[1], quat[1] = q[2], quat[2] = q[3], quat[3] = q[0];
  }
  std::array<double, 3> goal() const { return {x0_ - 0.3, y0_ - 0.45, 0.15}; }
  std::array<double, 2> safe_position() const noexcept { return {x0_, y0_}; }
  /// The hinge angle theta in [-2, 0] (0 closed, negative open), from `d`.
  double angle(const mjData* d) const noexcept { return d->qpos[hinge_qpos_]; }
  int hinge_qpos() const noexcept { return hinge_qpos_; }
  int hinge_dof() const noexcept { return hinge_dof_; }

  task_evaluation evaluate(const sawyer_frame& f) const {
    const auto& o = f.object;
    const auto& h = f.hand;
    const double theta = angle(f.data);
    const double grab = (std::clamp(f.action[3], -1.0, 1.0) + 1.0) / 2.0;
    // a funnel over the handle: far from it in x-y, the hand should be high
    const double r = std::hypot(h[0] - (o[0] - 0.05), h[1] - o[1]);
    const double floor = r <= 0.12 ? 0.0 : 0.04 * std::log(r - 0.12) + 0.4;
    const double above = h[2] >= floor ? 1.0 : tolerance(floor - h[2], 0.0, 0.01, floor / 2.0);
    const double in_place = tolerance(
        detail::norm3(h[0] - o[0], h[1] - o[1] - 0.03, h[2] - o[2] + 0.01), 0.0, 0.06, 0.5);
    const double ready = hamacher(above, in_place);
    constexpr double pi = std::numbers::pi;
    const double opened = 0.2 * (theta < -pi / 90.0 ? 1.0 : 0.0) +
                          0.8 * tolerance(2.0 * pi / 3.0 - std::abs(theta), 0.0, 0.5, pi / 3.0);
    const bool success = std::abs(o[0] - f.goal[0]) <= success_window;
    return {success ? 10.0 : 2.0 * hamacher(ready, grab) + 8.0 * opened, success};
  }

 private:
  int safe_body_ = -1, door_body_ = -1, handle_site_ = -1, goal_site_ = -1, hinge_qpos_ = -1,
      hinge_dof_ = -1;
  double safe_z_ = 0.15;
  double x0_ = 0.0, y0_ = 0.9;
};

using door_open_env = sawyer_env<door_open_task>;

namespace detail {
inline void door_move(const_vector_ref<double> obs, vector_ref<double> action, double tx, double ty,
                      double tz, double p, double grip) {
  action[0] = std::clamp(p * (tx - obs[0]), -1.0, 1.0);
  action[1] = std::clamp(p * (ty - obs[1]), -1.0, 1.0);
  action[2] = std::clamp(p * (tz - obs[2]), -1.0, 1.0);
  action[3] = grip;
}
}  // namespace detail

/// The scripted door-open expert (tasks.md 4), stateless, gripper always closed (+1). Reads the
/// hand (obs 0..2) and the handle point (obs 4..6); works on the 35- and the 39-dim observation.
/// Let d = o - (0.05, 0, 0): over a point just right of and behind the handle first (d + (0.06,
/// 0.02, 0.2)), down beside the grip bar, between it and the door (d + (0.06, 0.02, 0)), then
/// towards d with gain 25: the fingers hook behind the bar and drag it round while the target
/// follows the handle. If the handle gets more than 12 cm away in x-y it starts over.
inline void door_open_expert(const_vector_ref<double> obs, vector_ref<double> action) {
  const double dx = obs[4] - 0.05, dy = obs[5], dz = obs[6];
  if (std::hypot(obs[0] - dx, obs[1] - dy) > 0.12)
    detail::door_move(obs, action, dx + 0.06, dy + 0.02, dz + 0.2, 25.0, 1.0);
  else if (std::abs(obs[2] - dz) > 0.04)
    detail::door_move(obs, action, dx + 0.06, dy + 0.02, dz, 25.0, 1.0);
  else
    detail::door_move(obs, action, dx, dy, dz, 25.0, 1.0);
}

/// Behaviour for preference data: the expert's approach, then it hovers 10 cm over the gap
/// between the grip bar and the door without going down (the door stays shut).
inline void door_open_reach(const_vector_ref<double> obs, vector_ref<double> action) {
  const double dx = obs[4] - 0.05, dy = obs[5], dz = obs[6];
  if (std::hypot(obs[0] - dx, obs[1] - dy) > 0.12)
    detail::door_move(obs, action, dx + 0.06, dy + 0.02, dz + 0.2, 25.0, 1.0);
  else
    detail::door_move(obs, action, dx + 0.06, dy + 0.02, dz + 0.1, 25.0, 1.0);
}

/// Behaviour for preference data: pushes the wrong way. It comes down in front of the door's
/// middle and presses the panel towards the safe, against the closed stop (the door does not
/// move). The hinge follows from the goal (the last three observation entries): goal + (0.115,
/// 0.35). It presses only ~3 mm into the contact (the closed fingers reach 2.3 cm in front of
/// the hand): the mocap accumulates, so a target deeper inside would build force until the hand
/// broke through the 2 cm panel.
inline void door_open_push_closed(const_vector_ref<double> obs, vector_ref<double> action) {
  const index n = obs.size();
  const double px =
      obs[n - 3] + 0.115 + 0.2;  // 1.5 cm from the panel's middle towards its free edge
  const double face = obs[n - 2] + 0.35 - 0.01;  // the panel's front face when shut
  const double fy = face - 0.07, z = obs[6];
  const bool lined_up = std::abs(obs[0] - px) <= 0.03 && obs[1] < face - 0.015;
  if (lined_up && obs[1] > fy - 0.03 && std::abs(obs[2] - z) <= 0.04)
    detail::door_move(obs, action, px, face - 0.02, z, 25.0, 1.0);  // press the panel
  else if (lined_up && std::abs(obs[1] - fy) <= 0.03)
    detail::door_move(obs, action, px, fy, z, 25.0, 1.0);  // down in front of the panel
  else
    detail::door_move(obs, action, px, fy, z + 0.2, 25.0, 1.0);  // over to the front, high
}

/// Behaviour for preference data: the expert, but it lets go once the door is open by about
/// `angle` rad (estimated from the handle point and the safe, which it infers from the goal):
/// partial progress that fails. Default ~0.8 rad, half-way to the success window.
inline void door_open_partial(const_vector_ref<double> obs, vector_ref<double> action,
                              double angle = 0.8) {
  // the hinge is at goal + (0.3 - 0.185, 0.45 - 0.1) in x-y; the goal is the last three entries
  const index n = obs.size();
  const double hx = obs[n - 3] + 0.115, hy = obs[n - 2] + 0.35;
  const double theta = std::atan2(obs[5] - hy, obs[4] - hx) - std::atan2(-0.112, 0.38);
  if (theta > -angle) {
    door_open_expert(obs, action);
    return;
  }
  // let go: rise straight up and stay above the handle
  detail::door_move(obs, action, obs[0], obs[1], obs[6] + 0.2, 25.0, -1.0);
}

/// The expert alone at about half success (`--mix expert=1 --noise N`; the default data are now the
/// mixture of tasks.hpp, issue 14). Formerly the behaviour-data defaults of door-open for `plare
/// generate`: the expert with Gaussian action noise of std 2.0 (then clipped to [-1, 1]), no
/// epsilon-random actions. Measured with `plare generate --task door-open --episodes 300` (250
/// steps, randomisation on): episode success 51.3% (seed 1), 43.3% (seed 2); 100 episodes at noise
/// 0.6 / 1.0 / 1.4 / 3.0 gave 99 / 95 / 82 / 14%. The door is forgiving: once a finger is behind
/// the bar, noise rarely undoes it.
inline constexpr double door_open_default_noise = 2.0;
inline constexpr double door_open_default_epsilon = 0.0;

/// door-open for a `task_registry`: the environment and the scripted policies "expert", "reach"
/// (approach, then hover over the handle), "push-closed" (press the shut door the wrong way) and
/// "partial" (open it ~0.8 rad, then let go). The default behaviour data are the failure mixture
/// that `register_tasks` (tasks.hpp) sets.
inline task_info door_open_task_info() {
  task_info t;
  t.name = door_open_task::name;
  t.description = door_open_task::description;
  t.make_environment = [](const task_options& o) {
    sawyer_config c;
    if (o.episode_length > 0) c.episode_length = o.episode_length;
    return any_environment(door_open_env(c));
  };
  auto policy = [](void (*f)(const_vector_ref<double>, vector_ref<double>)) {
    return [f](const any_environment&) { return scripted_policy{f}; };
  };
  t.policies["expert"] = policy(door_open_expert);
  t.policies["reach"] = policy(door_open_reach);
  t.policies["push-closed"] = policy(door_open_push_closed);
  t.policies["partial"] =
      policy([](const_vector_ref<double> obs, vector_ref<double> a) { door_open_partial(obs, a); });
  t.default_noise = door_open_default_noise;
  t.default_epsilon = door_open_default_epsilon;
  return t;
}

}  // namespace mujoco
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file mujoco/plate_slide.hpp
/// @brief plate-slide (tasks.md 3.3) on the Sawyer base: push a plate over the table into a
///        hockey-style goal; the task, its environment type `plate_slide_env`, the scripted
///        expert of tasks.md 4 and behaviour policies for preference data, and its MJCF (our own,
///        primitives only, names prefixed `plr_`).
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error \
    "plare/mujoco/plate_slide.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <algorithm>
#include <array>
#include <cmath>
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

/// The plate and the goal of plate-slide (tasks.md 3.3). The plate `plr_plate` (box
/// `plr_plate_geom`, 10 x 10 x 3 cm, 0.05 kg) rides on two slides, `plr_plate_slide_x` (axis +x,
/// range [-0.2, 0.2]) and `plr_plate_slide_y` (axis +y, range [0, 0.3]), both damping 1, armature
/// 0.001, from (0, 0.6, 0.015): a point mass in the table plane with viscous damping; it has no
/// vertical or rotational freedom. Its contact with the table is excluded: with no freedom along
/// the normal the table could only add numerical noise.
/// The goal `plr_goal_frame` (static, moved per episode to (g_x, g_y, 0)) is a small goal 20 cm
/// wide, 15 deep and 18 tall, open towards the robot (-y): capsule rails along y at x = +-0.1,
/// front posts and a crossbar at goal y -0.0685 (the crossbar at z 0.174, so the 3 cm plate
/// slides in under it between the rails, inner gap +-0.092), a bottom bar at the back, and thin
/// net boxes on the sides, the top and the back (slanted, from y 0.082 at the bottom to 0.038
/// at the top).
inline constexpr std::string_view plate_xml = R"(
    <body name="plr_plate_base" pos="0 0.6 0.015">
      <body name="plr_plate">
        <joint name="plr_plate_slide_x" type="slide" axis="1 0 0" range="-0.2 0.2" damping="1" armature="0.001" limited="true"/>
        <joint name="plr_plate_slide_y" type="slide" axis="0 1 0" range="0 0.3" damping="1" armature="0.001" limited="true"/>
        <geom name="plr_plate_geom" class="plr_object" type="box" size="0.05 0.05 0.015" mass="0.05" rgba="0.20 0.45 0.75 1"/>
      </body>
    </body>
    <body name="plr_goal_frame" pos="0 0.875 0">
      <geom name="plr_goal_rail_l" class="plr_object" type="capsule" fromto="-0.1 -0.069 0.009 -0.1 0.077 0.009" size="0.008" rgba="0.85 0.85 0.85 1"/>
      <geom name="plr_goal_rail_r" class="plr_object" type="capsule" fromto="0.1 -0.069 0.009 0.1 0.077 0.009" size="0.008" rgba="0.85 0.85 0.85 1"/>
      <geom name="plr_goal_post_l" class="plr_object" type="capsule" fromto="-0.1 -0.0685 0.009 -0.1 -0.0685 0.173" size="0.008" rgba="0.85 0.2 0.15 1"/>
      <geom name="plr_goal_post_r" class="plr_object" type="capsule" fromto="0.1 -0.0685 0.009 0.1 -0.0685 0.173" size="0.008" rgba="0.85 0.2 0.15 1"/>
      <geom name="plr_goal_crossbar" class="plr_object" type="capsule" fromto="-0.1 -0.0685 0.174 0.1 -0.0685 0.174" size="0.008" rgba="0.85 0.2 0.15 1"/>
      <geom name="plr_goal_back_bar" class="plr_object" type="capsule" fromto="-0.1 0.077 0.009 0.1 0.077 0.009" size="0.008" rgba="0.85 0.85 0.85 1"/>
      <geom name="plr_goal_net_l" class="plr_object" type="box" pos="-0.1015 0.005 0.093" size="0.0035 0.075 0.084" rgba="0.9 0.9 0.9 0.35"/>
      <geom name="plr_goal_net_r" class="plr_object" type="box" pos="0.1015 0.005 0.093" size="0.0035 0.075 0.084" rgba="0.9 0.9 0.9 0.35"/>
      <geom name="plr_goal_net_top" class="plr_object" type="box" pos="0 -0.016 0.1765" size="0.103 0.054 0.0025" rgba="0.9 0.9 0.9 0.35"/>
      <geom name="plr_goal_net_back" class="plr_object" type="box" pos="0 0.06 0.0935" euler="0.2548 0 0" size="0.103 0.0025 0.0873" rgba="0.9 0.9 0.9 0.35"/>
    </body>
    <site name="plr_goal" pos="0 0.875 0" size="0.015" rgba="0.1 0.8 0.1 1" group="3"/>
)";

/// The contact exclusion plate-table (a top-level MJCF section).
inline constexpr std::string_view plate_contact_xml = R"(
  <contact>
    <exclude body1="plr_plate" body2="plr_table"/>
  </contact>
)";

/// plate-slide: push the plate from (0, 0.6) into the goal at (g_x, g_y, 0), g_x ~ U[-0.1, 0.1],
/// g_y ~ U[0.85, 0.9].  Object o = the plate's centre (q_x, 0.6 + q_y, 0.015); quaternion (x, y, z,
/// w) of the plate, constant (0, 0, 0, 1). Goal g = (g_x, g_y, 0). Success: |o - g| <= 0.07 in 3-D;
/// the goal lies in the table plane and the plate's centre 1.5 cm above it, so this is an x-y
/// distance of at most sqrt(0.07^2 - 0.015^2) = 0.0684. Reward (MetaWorld v2, max 10): 8 H(reach,
/// in_place), 10 once |o - g| < 0.05, with in_place = tol(|o - g|, [0, 0.05], |o_init - g|) (o_init
/// = (0, 0.6, 0), as the reference has it) and reach = tol(|tcp - o|, [0, 0.05], |init_tcp -
/// o_init|).
struct plate_slide_task {
  static constexpr const char* name = "plate-slide";
  static constexpr const char* description = "slide the plate into the goal";
  static constexpr std::size_t random_dim = 2;  ///< g_x, g_y
  static constexpr double success_distance = 0.07;
  static constexpr std::array<double, 3> object_init{0.0, 0.6, 0.0};

  std::string model_xml() const {
    return sawyer_model_xml("plare_plate_slide", plate_xml, plate_contact_xml);
  }

  void bind(const mjModel* m) {
    plate_geom_ = require_id(m, mjOBJ_GEOM, "plr_plate_geom");
    plate_body_ = require_id(m, mjOBJ_BODY, "plr_plate");
    goal_body_ = require_id(m, mjOBJ_BODY, "plr_goal_frame");
    goal_site_ = require_id(m, mjOBJ_SITE, "plr_goal");
    const int jx = require_id(m, mjOBJ_JOINT, "plr_plate_slide_x");
    const int jy = require_id(m, mjOBJ_JOINT, "plr_plate_slide_y");
    qpos_[0] = m->jnt_qposadr[jx], qpos_[1] = m->jnt_qposadr[jy];
    dof_[0] = m->jnt_dofadr[jx], dof_[1] = m->jnt_dofadr[jy];
  }

  void reset(mjModel* m, mjData* d, rng& g) {
    const double gxy[2] = {uniform(g, -0.1, 0.1), uniform(g, 0.85, 0.9)};
    apply_random_values(m, gxy);
    for (int i = 0; i < 2; ++i) d->qpos[qpos_[i]] = 0.0, d->qvel[dof_[i]] = 0.0;
  }
  void random_values(double* out) const { out[0] = gx_, out[1] = gy_; }
  void apply_random_values(mjModel* m, const double* in) {
    gx_ = in[0], gy_ = in[1];
    const auto g = goal();
    for (int i = 0; i < 3; ++i)
      m->body_pos[3 * goal_body_ + i] = g[i], m->site_pos[3 * goal_site_ + i] = g[i];
  }

  void object(const mjModel*, const mjData* d, double* pos, double* quat) const {
    const mjtNum* x = d->geom_xpos + 3 * plate_geom_;
    for (int i = 0; i < 3; ++i) pos[i] = x[i];
    const mjtNum* q = d->xquat + 4 * plate_body_;  // MuJoCo: w first
    quat[0] = q[1], quat[1] = q[2], quat[2] = q[3], quat[3] = q[0];
  }
  std::array<double, 3> goal() const { return {gx_, gy_, 0.0}; }
  /// The slide positions (q_x, q_y), from `d`.
  std::array<double, 2> slides(const mjData* d) const noexcept {
    return {d->qpos[qpos_[0]], d->qpos[qpos_[1]]};
  }
  int slide_qpos(int axis) const noexcept { return qpos_[axis]; }
  int slide_dof(int axis) const noexcept { return dof_[axis]; }

  task_evaluation evaluate(const sawyer_frame& f) const {
    const auto& o = f.object;
    const auto& g = f.goal;
    const double to_goal = detail::norm3(o[0] - g[0], o[1] - g[1], o[2] - g[2]);
    const double init_to_goal =
        detail::norm3(object_init[0] - g[0], object_init[1] - g[1], object_init[2] - g[2]);
    const double in_place = tolerance(to_goal, 0.0, 0.05, init_to_goal);
    const double reach_margin =
        detail::norm3(f.init_tcp[0] - object_init[0], f.init_tcp[1] - object_init[1],
                      f.init_tcp[2] - object_init[2]);
    const double reach = tolerance(detail::norm3(f.tcp[0] - o[0], f.tcp[1] - o[1], f.tcp[2] - o[2]),
                                   0.0, 0.05, reach_margin);
    return {to_goal < 0.05 ? 10.0 : 8.0 * hamacher(reach, in_place), to_goal <= success_distance};
  }

 private:
  int plate_geom_ = -1, plate_body_ = -1, goal_body_ = -1, goal_site_ = -1;
  int qpos_[2] = {-1, -1}, dof_[2] = {-1, -1};
  double gx_ = 0.0, gy_ = 0.875;
};

using plate_slide_env = sawyer_env<plate_slide_task>;

namespace detail {
inline void plate_move(const_vector_ref<double> obs, vector_ref<double> action, double tx,
                       double ty, double tz, double p, double grip) {
  action[0] = std::clamp(p * (tx - obs[0]), -1.0, 1.0);
  action[1] = std::clamp(p * (ty - obs[1]), -1.0, 1.0);
  action[2] = std::clamp(p * (tz - obs[2]), -1.0, 1.0);
  action[3] = grip;
}
/// The plate expert's three phases, pushing towards x = `aim_x` (the goal's x for the expert).
inline void plate_push(const_vector_ref<double> obs, vector_ref<double> action, double aim_x) {
  const double sx = obs[4], sy = obs[5] - 0.055, sz = obs[6] + 0.03;
  if (std::hypot(obs[0] - sx, obs[1] - sy) > 0.03)
    plate_move(obs, action, sx, sy, sz + 0.1, 10.0, -1.0);
  else if (std::abs(obs[2] - sz) > 0.04)
    plate_move(obs, action, sx, sy, sz, 10.0, -1.0);
  else
    plate_move(obs, action, aim_x, 0.9, sz, 10.0, -1.0);
}
}  // namespace detail

/// The scripted plate-slide expert (tasks.md 4), stateless, gripper always open (-1). Reads the
/// hand (obs 0..2), the plate (obs 4..6) and the goal (the last three entries); works on the 35-
/// and the 39-dim observation. Let s = o + (0, -0.055, 0.03), a point 5.5 cm behind the plate's
/// centre: over it first (s + (0, 0, 0.1)), down to it, then push towards (g_x, 0.9, s_z), all
/// with gain 10. The far finger rests on the plate's top and drags it; the target x steers it.
inline void plate_slide_expert(const_vector_ref<double> obs, vector_ref<double> action) {
  detail::plate_push(obs, action, obs[obs.size() - 3]);
}

/// Behaviour for preference data: the expert's approach, then it hovers 10 cm over the push
/// point without going down (the plate stays where it is).
inline void plate_slide_reach(const_vector_ref<double> obs, vector_ref<double> action) {
  const double sx = obs[4], sy = obs[5] - 0.055, sz = obs[6] + 0.03;
  detail::plate_move(obs, action, sx, sy, sz + 0.1, 10.0, -1.0);
}

/// Behaviour for preference data: pushes the plate forward like the expert but aims wide of the
/// goal, 20 cm to the side the goal is not on (mirrored about x = 0 and beyond): the plate ends
/// against the goal's side or beside it.
inline void plate_slide_wide(const_vector_ref<double> obs, vector_ref<double> action) {
  const double gx = obs[obs.size() - 3];
  detail::plate_push(obs, action, std::clamp(gx >= 0 ? gx - 0.2 : gx + 0.2, -0.2, 0.2));
}

/// The expert alone at about half success (`--mix expert=1 --noise N`; the default data are now the
/// mixture of tasks.hpp, issue 14). Formerly the behaviour-data defaults of plate-slide for `plare
/// generate`: the expert with Gaussian action noise of std 1.4 (then clipped to [-1, 1]), no
/// epsilon-random actions. Measured with `plare generate --task plate-slide --episodes 300` (250
/// steps, randomisation on): episode success 49.0% (seed 1), 49.7% (seed 2); 100 episodes at noise
/// 0.6 / 1.0 gave 99 / 87%.
inline constexpr double plate_slide_default_noise = 1.4;
inline constexpr double plate_slide_default_epsilon = 0.0;

/// plate-slide for a `task_registry`: the environment and the scripted policies "expert", "reach"
/// (approach, then hover behind the plate) and "wide" (push the plate past the goal's side). The
/// default behaviour data are the failure mixture that `register_tasks` (tasks.hpp) sets.
inline task_info plate_slide_task_info() {
  task_info t;
  t.name = plate_slide_task::name;
  t.description = plate_slide_task::description;
  t.make_environment = [](const task_options& o) {
    sawyer_config c;
    if (o.episode_length > 0) c.episode_length = o.episode_length;
    return any_environment(plate_slide_env(c));
  };
  auto policy = [](void (*f)(const_vector_ref<double>, vector_ref<double>)) {
    return [f](const any_environment&) { return scripted_policy{f}; };
  };
  t.policies["expert"] = policy(plate_slide_expert);
  t.policies["reach"] = policy(plate_slide_reach);
  t.policies["wide"] = policy(plate_slide_wide);
  t.default_noise = plate_slide_default_noise;
  t.default_epsilon = plate_slide_default_epsilon;
  return t;
}

}  // namespace mujoco
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file mujoco/sweep_into.hpp
/// @brief sweep-into (tasks.md 3.4) on the Sawyer base: the table with a hole, the cube, the
///        task, its environment type `sweep_into_env`, the scripted expert of tasks.md 4 and
///        behaviour policies for preference data (reach, beside, short).
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error \
    "plare/mujoco/sweep_into.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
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

/// The table with a square hole of sweep-into (tasks.md 1.8, basic_scene_b), from boxes: a 10 cm
/// top slab (z in [-0.05, 0.05], top surface z = 0.05) of four boxes around the hole x in
/// [-0.08, 0.08], y in [0.76, 0.92] (centre (0, 0.84)), and a base box under everything whose top
/// z = 0 is the hole's floor, so the hole is 5 cm deep. Footprint x in [-0.7, 0.7], y in
/// [0.2, 1.0]; no retaining walls. The hole floor carries a dark, non-colliding plate so the
/// hole reads as a hole in the frames.
inline constexpr std::string_view hole_table_xml = R"(
    <!-- table with a hole: slab z -0.05..0.05 around the hole x -0.08..0.08, y 0.76..0.92; floor z = 0 -->
    <body name="plr_table" pos="0 0 0">
      <geom name="plr_table_base" class="plr_table" type="box" pos="0 0.6 -0.46" size="0.7 0.4 0.46"/>
      <geom name="plr_slab_near" class="plr_table" type="box" pos="0 0.48 0" size="0.7 0.28 0.05"/>
      <geom name="plr_slab_far" class="plr_table" type="box" pos="0 0.96 0" size="0.7 0.04 0.05"/>
      <geom name="plr_slab_left" class="plr_table" type="box" pos="-0.39 0.84 0" size="0.31 0.08 0.05"/>
      <geom name="plr_slab_right" class="plr_table" type="box" pos="0.39 0.84 0" size="0.31 0.08 0.05"/>
      <geom name="plr_hole_floor" type="box" pos="0 0.84 0.0005" size="0.08 0.08 0.0005" contype="0" conaffinity="0"
            group="1" rgba="0.08 0.07 0.07 1"/>
    </body>

)";

/// The cube of sweep-into (tasks.md 3.4): body `plr_cube` on the free joint `plr_cube_free`
/// (damping 0, armature 0), mass 0.01 kg with the reference's enormous rotational inertia
/// (1e5 on the diagonal: its orientation is practically locked), geom `plr_cube_geom` a 4 cm box,
/// friction (1, 0.1, 0.002), condim 4, solimp (0.99, 0.99, 0.01), solref (0.01, 1). Its model
/// pose rests on the table top (centre z = 0.07) rather than inside the slab as the reference's
/// does (tasks.md 3.4, 6.8). The goal site `plr_goal` (hidden, group 3) marks the hole centre.
inline constexpr std::string_view cube_xml = R"(
    <body name="plr_cube" pos="0 0.6 0.07">
      <joint name="plr_cube_free" type="free" damping="0" armature="0"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="100000 100000 100000"/>
      <geom name="plr_cube_geom" class="plr_object" type="box" size="0.02 0.02 0.02" friction="1 0.1 0.002" condim="4"
            solimp="0.99 0.99 0.01" solref="0.01 1" rgba="0.85 0.22 0.15 1"/>
    </body>
    <site name="plr_goal" pos="0 0.84 0.02" size="0.02" rgba="0.1 0.8 0.1 1" group="3"/>
)";

/// The cube's contacts with the fingers, as explicit pairs (the automatic ones are excluded):
/// friction and condim as the geoms' would mix, impedance 0.9999. MuJoCo regularises each
/// contact by its diagonal inverse mass, which the 10 g cube dominates; with the geoms' own
/// impedance (~0.97) the kp-400 fingers squeeze straight through the cube and, on release, fling
/// it metres away. At 0.9999 a closed gripper stops on the cube's faces.
inline constexpr std::string_view cube_finger_contacts_xml = R"(
  <contact>
    <exclude body1="plr_cube" body2="plr_right_claw"/>
    <exclude body1="plr_cube" body2="plr_left_claw"/>
    <pair geom1="plr_cube_geom" geom2="plr_right_pad" condim="4" friction="2 2 0.1 0.002 0.002" margin="0.001"
          solref="0.01 1" solimp="0.9999 0.9999 0.001"/>
    <pair geom1="plr_cube_geom" geom2="plr_left_pad" condim="4" friction="2 2 0.1 0.002 0.002" margin="0.001"
          solref="0.01 1" solimp="0.9999 0.9999 0.001"/>
    <pair geom1="plr_cube_geom" geom2="plr_right_claw_geom" condim="4" friction="1 1 0.1 0.002 0.002" margin="0.001"
          solref="0.01 1" solimp="0.9999 0.9999 0.001"/>
    <pair geom1="plr_cube_geom" geom2="plr_left_claw_geom" condim="4" friction="1 1 0.1 0.002 0.002" margin="0.001"
          solref="0.01 1" solimp="0.9999 0.9999 0.001"/>
  </contact>
)";

/// sweep-into: sweep the cube (x0 ~ U[-0.1, 0.1], y0 ~ U[0.6, 0.7], resampled while it lies
/// within 0.15 of the hole centre in x-y) into the hole centred at (0, 0.84).
///
/// Object o = the cube's position, quaternion (x, y, z, w) of the cube (~(0, 0, 0, 1)); goal
/// g = (0, 0.84, 0.02). Success: |o - t| <= 0.05 with t = (0, 0.84, o_z), i.e. the cube centre
/// within 5 cm of the hole centre horizontally (it counts while the cube still slides over the
/// hole). Reward (MetaWorld v2, max 10): 2 G + 6 H(G, I), 10 once |o - t| < 0.05, with
/// I = tol(|o - t|, [0, 0.05], |o_init - t|) and G the caging reward of tasks.md 3.4 on the pad
/// centres. The pads' "initial" positions in its margins are those of the open hand at the
/// default reset pose (init_tcp -+ 0.047 in y), the reference's intent, not its live-view
/// artefact (tasks.md 3.4, 6.8).
struct sweep_into_task {
  static constexpr const char* name = "sweep-into";
  static constexpr const char* description = "sweep the red cube into the hole in the table";
  static constexpr std::size_t random_dim = 3;  ///< o_init = (x0, y0, z0)
  static constexpr std::array<double, 3> hole{0.0, 0.84, 0.02};
  static constexpr double success_radius = 0.05;
  static constexpr double reject_radius = 0.15;
  static constexpr double cube_half = 0.02;
  static constexpr double table_top = 0.05;

  std::string model_xml() const {
    return sawyer_model_xml("plare_sweep_into", cube_xml, cube_finger_contacts_xml, hole_table_xml);
  }

  void bind(const mjModel* m) {
    cube_body_ = require_id(m, mjOBJ_BODY, "plr_cube");
    cube_geom_ = require_id(m, mjOBJ_GEOM, "plr_cube_geom");
    contype_ = m->geom_contype[cube_geom_];
    conaffinity_ = m->geom_conaffinity[cube_geom_];
    const int j = require_id(m, mjOBJ_JOINT, "plr_cube_free");
    qpos_ = m->jnt_qposadr[j];
    dof_ = m->jnt_dofadr[j];
    right_pad_ = require_id(m, mjOBJ_GEOM, "plr_right_pad");
    left_pad_ = require_id(m, mjOBJ_GEOM, "plr_left_pad");
    // the open pads' offsets from the hand centre in y (hand local y = world y)
    const int rc = require_id(m, mjOBJ_BODY, "plr_right_claw"),
              lc = require_id(m, mjOBJ_BODY, "plr_left_claw");
    right_pad_dy_ = m->body_pos[3 * rc + 1] + m->geom_pos[3 * right_pad_ + 1];
    left_pad_dy_ = m->body_pos[3 * lc + 1] + m->geom_pos[3 * left_pad_ + 1];
  }

  /// Samples (x0, y0) and puts the cube there at rest, at the height it settled to on the table
  /// top in the default reset (the reference does the same), orientation identity. During CPL's
  /// randomised hand reset that follows the cube does not collide (`after_reset` puts it back at
  /// its start at rest): the 10 g cube is soft against the arm's weld (MuJoCo's constraints are
  /// mass-normalised), so a hand sweeping through it on its way would fling it, sometimes into
  /// the hole, a success at step 0.
  void reset(mjModel* m, mjData* d, rng& g) {
    double x = 0, y = 0;
    do {
      x = uniform(g, -0.1, 0.1);
      y = uniform(g, 0.6, 0.7);
    } while (std::hypot(x - hole[0], y - hole[1]) < reject_radius);
    const double init[3] = {x, y, d->qpos[qpos_ + 2]};
    apply_random_values(m, init);
    m->geom_contype[cube_geom_] = 0;
    m->geom_conaffinity[cube_geom_] = 0;
    place(d);
  }
  void after_reset(mjModel* m, mjData* d) {
    m->geom_contype[cube_geom_] = contype_;
    m->geom_conaffinity[cube_geom_] = conaffinity_;
    place(d);
  }
  void random_values(double* out) const { std::copy(init_.begin(), init_.end(), out); }
  void apply_random_values(mjModel*, const double* in) { std::copy(in, in + 3, init_.begin()); }

  void object(const mjModel*, const mjData* d, double* pos, double* quat) const {
    const mjtNum* x = d->xpos + 3 * cube_body_;
    pos[0] = x[0], pos[1] = x[1], pos[2] = x[2];
    const mjtNum* q = d->xquat + 4 * cube_body_;  // (w, x, y, z) -> (x, y, z, w)
    quat[0] = q[1], quat[1] = q[2], quat[2] = q[3], quat[3] = q[0];
  }
  std::array<double, 3> goal() const { return hole; }
  /// The cube's position at the episode start, before the hand reset (reward margin).
  const std::array<double, 3>& cube_init() const noexcept { return init_; }
  int cube_qpos() const noexcept { return qpos_; }
  int cube_dof() const noexcept { return dof_; }
  int right_pad_geom() const noexcept { return right_pad_; }
  int left_pad_geom() const noexcept { return left_pad_; }
  /// y offsets of the open pads' centres from the hand centre (-0.047, +0.047).
  double right_pad_offset() const noexcept { return right_pad_dy_; }
  double left_pad_offset() const noexcept { return left_pad_dy_; }

  task_evaluation evaluate(const sawyer_frame& f) const {
    const auto& o = f.object;
    const double to_target = std::hypot(o[0] - hole[0], o[1] - hole[1]);  // t = (0, 0.84, o_z)
    const double margin = detail::norm3(init_[0] - hole[0], init_[1] - hole[1], init_[2] - o[2]);
    const double in_place = tolerance(to_target, 0.0, success_radius, margin);
    const double grasped = caging(f);
    double reward = 2.0 * grasped + 6.0 * hamacher(grasped, in_place);
    if (to_target < success_radius) reward = 10.0;
    return {reward, to_target <= success_radius};
  }

  /// The caging term G of tasks.md 3.4 (object "radius" 0.02, pad margin 0.05).
  double caging(const sawyer_frame& f) const {
    const auto& o = f.object;
    const mjtNum* pr = f.data->geom_xpos + 3 * right_pad_;
    const mjtNum* pl = f.data->geom_xpos + 3 * left_pad_;
    const double dr = o[1] - pr[1], dl = pl[1] - o[1];
    const double init_r = f.init_tcp[1] + right_pad_dy_, init_l = f.init_tcp[1] + left_pad_dy_;
    const double mr = std::abs(std::abs(o[1] - init_r) - 0.05),
                 ml = std::abs(std::abs(o[1] - init_l) - 0.05);
    const double y_cage = hamacher(tolerance(dr, 0.02, 0.05, mr), tolerance(dl, 0.02, 0.05, ml));
    const double y_grip = hamacher(tolerance(dr, 0.02, 0.025, mr), tolerance(dl, 0.02, 0.025, ml));
    const double xz = std::hypot(f.tcp[0] - o[0], f.tcp[2] - o[2]);
    const double xz_margin = std::hypot(init_[0] - f.init_tcp[0], init_[2] - f.init_tcp[2]) - 0.01;
    const double xz_cage = tolerance(xz, 0.0, 0.01, xz_margin);
    const double cage = hamacher(y_cage, xz_cage);
    const double grip = cage > 0.95 ? y_grip : 0.0;
    return (cage + grip) / 2.0;
  }

 private:
  void place(mjData* d) const {
    for (int i = 0; i < 3; ++i) d->qpos[qpos_ + i] = init_[static_cast<std::size_t>(i)];
    d->qpos[qpos_ + 3] = 1.0;
    for (int i = 4; i < 7; ++i) d->qpos[qpos_ + i] = 0.0;
    for (int i = 0; i < 6; ++i) d->qvel[dof_ + i] = 0.0;
  }
  int cube_geom_ = -1, contype_ = 1, conaffinity_ = 1;
  int cube_body_ = -1, qpos_ = -1, dof_ = -1, right_pad_ = -1, left_pad_ = -1;
  double right_pad_dy_ = -0.047, left_pad_dy_ = 0.047;
  std::array<double, 3> init_{0.0, 0.6, 0.07};
};

using sweep_into_env = sawyer_env<sweep_into_task>;

namespace detail {
inline void sweep_move(const_vector_ref<double> obs, const std::array<double, 3>& t, double p,
                       vector_ref<double> a) {
  for (int i = 0; i < 3; ++i)
    a[i] = std::clamp(p * (t[static_cast<std::size_t>(i)] - obs[i]), -1.0, 1.0);
}
/// The expert's phase targets: above the cube, down to it, then `push` (the hole for the expert).
inline std::array<double, 3> sweep_target(const_vector_ref<double> obs,
                                          const std::array<double, 3>& push) {
  const double hx = obs[0], hy = obs[1], hz = obs[2];
  const std::array<double, 3> c{obs[4] - 0.005, obs[5], obs[6] + 0.01};
  if (std::hypot(hx - c[0], hy - c[1]) > 0.04) return {c[0], c[1], c[2] + 0.3};
  if (std::abs(hz - c[2]) > 0.04) return c;
  return push;
}
/// The expert's gripper: open (-1) away from the cube, +0.7 (a partial close that grips the 4 cm
/// cube) at it.
inline double sweep_grip(const_vector_ref<double> obs) {
  const bool away =
      std::hypot(obs[0] - obs[4], obs[1] - obs[5]) > 0.04 || std::abs(obs[2] - obs[6]) > 0.15;
  return away ? -1.0 : 0.7;
}
}  // namespace detail

/// The scripted sweep-into expert (tasks.md 4), stateless, gain 25. Reads the hand (obs 0..2),
/// the cube (obs 4..6) and the goal (the last 3 of the 35- or 39-dim observation). Let
/// c = o + (-0.005, 0, 0.01): above the cube (c + (0, 0, 0.3)), down to c, then to the goal;
/// the gripper grips (+0.7) once the hand is at the cube.
inline void sweep_into_expert(const_vector_ref<double> obs, vector_ref<double> action) {
  const index n = obs.size();
  const std::array<double, 3> g{obs[n - 3], obs[n - 2], obs[n - 1]};
  detail::sweep_move(obs, detail::sweep_target(obs, g), 25.0, action);
  action[3] = detail::sweep_grip(obs);
}

/// Behaviour policy: the expert's approach, then it hovers at the cube with the gripper open and
/// never moves it (a plausible failure for preference data).
inline void sweep_into_reach(const_vector_ref<double> obs, vector_ref<double> action) {
  const std::array<double, 3> c{obs[4] - 0.005, obs[5], obs[6] + 0.01};
  detail::sweep_move(obs, detail::sweep_target(obs, c), 25.0, action);
  action[3] = -1.0;
}

/// Behaviour policy: grips the cube like the expert but sweeps it beside the hole: first
/// sideways to x = +-0.2 (the side of the cube's start) at its current y, then to y = 0.84 there,
/// so it ends on the table top 0.12 beside the hole's edge without passing over the hole.
inline void sweep_into_beside(const_vector_ref<double> obs, vector_ref<double> action) {
  const index n = obs.size();
  // the side is the cube's: a cube that has drifted past the centre line is not dragged back across
  const double side = obs[4] >= obs[n - 3] ? 1.0 : -1.0;
  const double x = obs[n - 3] + side * 0.2;
  const bool aside = std::abs(obs[4] - obs[n - 3]) > 0.17;
  const std::array<double, 3> aim{x, aside ? obs[n - 2] : obs[5], obs[n - 1]};
  detail::sweep_move(obs, detail::sweep_target(obs, aim), 25.0, action);
  action[3] = detail::sweep_grip(obs);
}

/// Behaviour policy: grips the cube like the expert and sweeps it towards the hole, but stops
/// short: the hand aims at (hole x, 0.70), so the cube ends on the table top in front of the hole
/// (its far edge ~3 cm before the hole's near edge y = 0.76, its centre ~0.13 from the hole's).
inline void sweep_into_short(const_vector_ref<double> obs, vector_ref<double> action) {
  const index n = obs.size();
  const std::array<double, 3> aim{obs[n - 3], 0.70, obs[n - 1]};
  detail::sweep_move(obs, detail::sweep_target(obs, aim), 25.0, action);
  action[3] = detail::sweep_grip(obs);
}

/// The expert alone at about half success (`--mix expert=1 --noise N`; the default data are now the
/// mixture of tasks.hpp, issue 14). Formerly the behaviour-data defaults of sweep-into for `plare
/// generate`: the expert with Gaussian action noise of std 1.6 (then clipped to [-1, 1]), no
/// epsilon-random actions. Measured over 100 seeded episodes of 250 steps, randomisation on:
/// episode success 50% at 1.6, 38% at 1.8, 70% at 1.5 (before the finger contact pairs), 95% at
/// 0.6.
inline constexpr double sweep_into_default_noise = 1.6;
inline constexpr double sweep_into_default_epsilon = 0.0;

/// The registry entry of "sweep-into", with the scripted policies "expert" (tasks.md 4), "reach"
/// (approach, then hover at the cube), "beside" (sweep it beside the hole) and "short" (stop in
/// front of the hole). The default behaviour data are the failure mixture that `register_tasks`
/// (tasks.hpp) sets.
inline task_info sweep_into_task_info() {
  task_info t;
  t.name = sweep_into_task::name;
  t.description = sweep_into_task::description;
  t.make_environment = [](const task_options& o) {
    sawyer_config c;
    if (o.episode_length > 0) c.episode_length = o.episode_length;
    return any_environment(sweep_into_env(c));
  };
  auto add = [&t](const char* name, void (*f)(const_vector_ref<double>, vector_ref<double>)) {
    t.policies[name] = [f](const any_environment&) { return scripted_policy{f}; };
  };
  add("expert", &sweep_into_expert);
  add("reach", &sweep_into_reach);
  add("beside", &sweep_into_beside);
  add("short", &sweep_into_short);
  t.default_noise = sweep_into_default_noise;
  t.default_epsilon = sweep_into_default_epsilon;
  return t;
}

}  // namespace mujoco
PLARE_END_NAMESPACE

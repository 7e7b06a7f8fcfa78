// SPDX-License-Identifier: MIT
/// @file mujoco/tasks.hpp
/// @brief Registers the MuJoCo tasks ("drawer-open") in a `plare::task_registry`.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/tasks.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <utility>

#include "plare/env/any_environment.hpp"
#include "plare/mujoco/behaviour.hpp"
#include "plare/mujoco/door_open.hpp"
#include "plare/mujoco/drawer_open.hpp"
#include "plare/mujoco/plate_slide.hpp"
#include "plare/mujoco/sweep_into.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The default behaviour mixture of drawer-open (mujoco/behaviour.hpp), measured with
/// `plare generate --task drawer-open --episodes 200` (250 steps, randomisation on): see
/// examples/docs/mujoco.md for the episode success per component and seed. The miscalibrated
/// expert sees the handle 4-10 cm too high (the `d4` mixture): with the 3-8 cm of the other
/// tasks' recipe BC reached 78.7 % at budget C, above the 30-70 % band; with 4-10 cm 69.3 %, and
/// oracle CPL 93.3 % (3 seeds each).
inline sawyer_mix drawer_open_default_mix() {
  sawyer_mix m;
  m.offset_low = 0.04;
  m.offset_high = 0.10;
  return m;
}

/// The default behaviour mixtures of door-open and sweep-into: `sawyer_mix`'s recipe (expert
/// 35 %, stop early 15 %, miscalibrated 15 %: the object seen 3-8 cm too high, reach 20 %; the
/// drawer-open default above differs only in its 4-10 cm) with
/// the task's own wrong way (15 %); sweep-into takes 5 % from reach to the expert (with 35 % it
/// gave 42.5 % episode success, at the rule's lower edge). plate-slide's is the `plate7` mixture
/// (expert 40 %, stop early 40 %, reach 10 %, wide 10 %, no miscalibrated expert: with one, BC
/// at budget C read 4-8 %; without, 49.3 % over 3 seeds, and oracle CPL 17.3 points above it).
/// Measured with `plare generate --task T --episodes 200` (examples/docs/mujoco.md).
inline sawyer_mix door_open_default_mix() {
  sawyer_mix m;
  m.wrong_way_policy = "push-closed";
  return m;
}
inline sawyer_mix plate_slide_default_mix() {
  sawyer_mix m;
  m.expert = 0.40;
  m.stop_early = 0.40;
  m.miscalibrated = 0;
  m.reach = 0.10;
  m.wrong_way = 0.10;
  m.wrong_way_policy = "wide";
  return m;
}
inline sawyer_mix sweep_into_default_mix() {
  sawyer_mix m;
  m.expert = 0.40;
  m.reach = 0.15;
  m.wrong_way_policy = "beside";
  return m;
}

namespace detail {
inline task_info with_mix(task_info t, const sawyer_mix& m) {
  t.default_noise = m.noise;
  t.default_epsilon = 0.0;
  t.default_behaviour = sawyer_behaviour(m);
  return t;
}
}  // namespace detail

/// Adds "drawer-open" (scripted policies "expert", "reach": approach, then hover at the handle,
/// and "lift": approach, then pull the handle up instead of out) to `registry`, with its default
/// mixture.
inline void register_tasks(task_registry& registry) {
  task_info t;
  t.name = drawer_open_task::name;
  t.description = drawer_open_task::description;
  t.make_environment = [](const task_options& o) {
    sawyer_config c;
    if (o.episode_length > 0) c.episode_length = o.episode_length;
    return any_environment(drawer_open_env(c));
  };
  t.policies["expert"] = [](const any_environment&) {
    return scripted_policy{
        [](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_expert(obs, a); }};
  };
  t.policies["reach"] = [](const any_environment&) {
    return scripted_policy{
        [](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_reach(obs, a); }};
  };
  t.policies["lift"] = [](const any_environment&) {
    return scripted_policy{
        [](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_lift(obs, a); }};
  };
  t.default_noise = drawer_open_default_mix().noise;
  t.default_epsilon = 0.0;
  t.default_behaviour = sawyer_behaviour(drawer_open_default_mix());
  registry.add(std::move(t));
  registry.add(detail::with_mix(door_open_task_info(), door_open_default_mix()));
  registry.add(detail::with_mix(plate_slide_task_info(), plate_slide_default_mix()));
  registry.add(detail::with_mix(sweep_into_task_info(), sweep_into_default_mix()));
}

}  // namespace mujoco
PLARE_END_NAMESPACE

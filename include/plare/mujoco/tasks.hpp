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

/// The default behaviour mixture of drawer-open (mujoco/behaviour.hpp), measured with
/// `plare generate --task drawer-open --episodes 200` (250 steps, randomisation on): see
/// examples/docs/mujoco.md for the episode success per component and seed.
inline sawyer_mix drawer_open_default_mix() {
  sawyer_mix m;
  return m;
}

/// Adds "drawer-open" (scripted policies "expert", "reach": approach, then hover at the handle,
/// and "lift": approach, then pull the handle up instead of out) to `registry`, with its default mixture.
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
    return scripted_policy{[](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_expert(obs, a); }};
  };
  t.policies["reach"] = [](const any_environment&) {
    return scripted_policy{[](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_reach(obs, a); }};
  };
  t.policies["lift"] = [](const any_environment&) {
    return scripted_policy{[](const_vector_ref<double> obs, vector_ref<double> a) { drawer_open_lift(obs, a); }};
  };
  t.default_noise = drawer_open_default_mix().noise;
  t.default_epsilon = 0.0;
  t.default_behaviour = sawyer_behaviour(drawer_open_default_mix());
  registry.add(std::move(t));
  registry.add(door_open_task_info());
  registry.add(plate_slide_task_info());
  registry.add(sweep_into_task_info());
}

}  // namespace mujoco
PLARE_END_NAMESPACE

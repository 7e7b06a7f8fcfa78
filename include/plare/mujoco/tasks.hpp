// SPDX-License-Identifier: MIT
/// @file mujoco/tasks.hpp
/// @brief Registers the MuJoCo tasks ("drawer-open") in a `plare::task_registry`.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/tasks.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <utility>

#include "plare/env/any_environment.hpp"
#include "plare/mujoco/door_open.hpp"
#include "plare/mujoco/drawer_open.hpp"
#include "plare/mujoco/plate_slide.hpp"
#include "plare/mujoco/sweep_into.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {

/// Behaviour-data defaults of drawer-open for `plare generate`: the expert with Gaussian action
/// noise of std 1.4 (then clipped to [-1, 1]), no epsilon-random actions. Measured with
/// `plare generate --task drawer-open --episodes 300` (250 steps, randomisation on): episode
/// success 51.7% (seed 1) and 47.7% (seed 2); noise 1.3 gives 57.0% and 55.7%, 0.3 gives 100%.
inline constexpr double drawer_open_default_noise = 1.4;
inline constexpr double drawer_open_default_epsilon = 0.0;

/// Adds "drawer-open" (scripted policies "expert" and "reach": approach, then hover at the
/// handle) to `registry`. The default behaviour mix is the expert alone.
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
  t.default_noise = drawer_open_default_noise;
  t.default_epsilon = drawer_open_default_epsilon;
  registry.add(std::move(t));
  registry.add(door_open_task_info());
  registry.add(plate_slide_task_info());
  registry.add(sweep_into_task_info());
}

}  // namespace mujoco
PLARE_END_NAMESPACE

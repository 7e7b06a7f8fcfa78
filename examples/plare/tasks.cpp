// SPDX-License-Identifier: MIT
#include "tasks.hpp"

#include <plare/env/point_mass.hpp>
#ifdef PLARE_HAS_MUJOCO
#include <plare/mujoco/tasks.hpp>
#endif

namespace plare_cli {
const plare::task_registry& tasks() {
  static const plare::task_registry registry = [] {
    plare::task_registry r;
    plare::register_point_mass(r);
#ifdef PLARE_HAS_MUJOCO
    plare::mujoco::register_tasks(r);
#endif
    return r;
  }();
  return registry;
}
}  // namespace plare_cli

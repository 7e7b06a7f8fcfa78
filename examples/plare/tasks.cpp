// SPDX-License-Identifier: MIT
#include "tasks.hpp"

#include <plare/env/point_mass.hpp>

namespace plare_cli {
const plare::task_registry& tasks() {
  static const plare::task_registry registry = [] {
    plare::task_registry r;
    plare::register_point_mass(r);
    return r;
  }();
  return registry;
}
}  // namespace plare_cli

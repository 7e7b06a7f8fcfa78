// SPDX-License-Identifier: MIT
// The program's task registry: every task the build has, by name.
#pragma once

#include <plare/env/any_environment.hpp>

namespace plare_cli {
/// point-mass always; the MuJoCo tasks when the build has plare::mujoco.
const plare::task_registry& tasks();
}  // namespace plare_cli

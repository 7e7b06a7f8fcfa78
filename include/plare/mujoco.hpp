// SPDX-License-Identifier: MIT
/// @file mujoco.hpp
/// @brief The plare::mujoco component in one include: the MuJoCo model wrapper, offscreen
///        rendering (OSMesa or EGL), the Sawyer tasks and their registration. Link plare::mujoco.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include "plare/mujoco/assets.hpp"
#include "plare/mujoco/behaviour.hpp"
#include "plare/mujoco/door_open.hpp"
#include "plare/mujoco/drawer_open.hpp"
#include "plare/mujoco/model.hpp"
#include "plare/mujoco/plate_slide.hpp"
#include "plare/mujoco/render.hpp"
#include "plare/mujoco/reward.hpp"
#include "plare/mujoco/sawyer.hpp"
#include "plare/mujoco/sweep_into.hpp"
#include "plare/mujoco/tasks.hpp"

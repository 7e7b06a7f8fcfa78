// SPDX-License-Identifier: MIT
/// @file npz.hpp
/// @brief The plare::npz component in one include: .npz archives through libzip, CPL's and
///        PLARE's segment files. Link plare::npz.
#pragma once

#if !defined(PLARE_HAS_NPZ)
#error "plare/npz.hpp needs the plare::npz CMake target (it defines PLARE_HAS_NPZ)"
#endif

#include "plare/npz/cpl_npz.hpp"
#include "plare/npz/npz.hpp"

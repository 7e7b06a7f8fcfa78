// SPDX-License-Identifier: MIT
/// @file mujoco/reward.hpp
/// @brief The dm_control-style reward building blocks MetaWorld v2 uses (tasks.md 1.6):
///        `tolerance` with the long-tail sigmoid and the Hamacher product.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/reward.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <cmath>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE
namespace detail {}  // namespace detail
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// 1 inside [lo, hi]; outside, the long-tail sigmoid 1 / (1 + (3 d)^2) of the distance to the
/// nearer bound in units of `margin` (so the value at one margin is 0.1). margin 0: 0 outside.
inline double tolerance(double x, double lo, double hi, double margin) noexcept {
  if (x >= lo && x <= hi) return 1.0;
  if (margin <= 0) return 0.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  const double s = 3.0 * d;  // sqrt(1 / 0.1 - 1)
  return 1.0 / (1.0 + s * s);
}

/// Hamacher product a b / (a + b - a b) of two values in [0, 1]; 0 when both are 0.
inline double hamacher(double a, double b) noexcept {
  const double den = a + b - a * b;
  return den > 0 ? a * b / den : 0.0;
}

}  // namespace mujoco
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file train/schedule.hpp
/// @brief Learning-rate schedules (`Schedule` models): constant, CPL's two phases with a linear
///        warm-up, and cosine annealing (IQL's).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "plare/concepts/schedule.hpp"
#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
inline void require_rate(double lr, const char* what) {
  if (!(std::isfinite(lr) && lr > 0)) [[unlikely]]
    throw usage_error(what, "must be positive and finite, got " + std::to_string(lr));
}
}  // namespace detail

/// One phase, one rate: BC's schedule (CPL's dummy LambdaLR(1.0)).
struct constant_schedule {
  using schedule_concept = schedule_tag;
  double lr = 1e-4;

  double learning_rate(index) const noexcept { return lr; }
  index phase(index) const noexcept { return 0; }
  bool restarts_after(index) const noexcept { return false; }
};

/// CPL's schedule (algorithm.md A.5): phase 0 (BC) for updates 0 .. first_phase - 1 at the base
/// rate; after update first_phase - 1 the optimizer restarts, and phase 1 warms the rate up
/// linearly, update k >= first_phase using lr * min(1, (k - first_phase + 1) / warmup): the first
/// phase-1 update has lr / warmup. Kept from CPL: with first_phase = 0 there is no switch, so no
/// warm-up either, and the rate is the base rate throughout.
struct two_phase_schedule {
  using schedule_concept = schedule_tag;
  double lr = 1e-4;
  index first_phase = 0;  ///< updates in phase 0
  index warmup = 0;       ///< warm-up length of phase 1 (0: none)

  /// A first phase that never ends: the constant schedule, as one type (the program's `--algo bc`).
  static two_phase_schedule constant(double lr) noexcept {
    return {lr, std::numeric_limits<index>::max(), 0};
  }

  double learning_rate(index k) const noexcept {
    if (k < first_phase || first_phase == 0 || warmup == 0) return lr;
    const double done = static_cast<double>(k - first_phase + 1);
    return lr * std::min(1.0, done / static_cast<double>(warmup));
  }
  index phase(index k) const noexcept { return k < first_phase ? 0 : 1; }
  bool restarts_after(index k) const noexcept { return first_phase > 0 && k == first_phase - 1; }
};

/// Cosine annealing over `total` updates (PyTorch's CosineAnnealingLR with T_max = total, the
/// schedule of IQL's actor): lr_min + (lr - lr_min) (1 + cos(pi k / total)) / 2, then lr_min.
struct cosine_schedule {
  using schedule_concept = schedule_tag;
  double lr = 3e-4;
  index total = 1;
  double lr_min = 0;

  double learning_rate(index k) const noexcept {
    if (k >= total) return lr_min;
    const double c =
        std::cos(std::numbers::pi * static_cast<double>(k) / static_cast<double>(total));
    return lr_min + (lr - lr_min) * 0.5 * (1 + c);
  }
  index phase(index) const noexcept { return 0; }
  bool restarts_after(index) const noexcept { return false; }
};

static_assert(Schedule<constant_schedule> && Schedule<two_phase_schedule> &&
              Schedule<cosine_schedule>);

PLARE_END_NAMESPACE

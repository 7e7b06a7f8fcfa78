// SPDX-License-Identifier: MIT
/// @file concepts/schedule.hpp
/// @brief The `Schedule` concept: the learning rate, the phase and the optimizer restarts of a
///        training run, as functions of the update's index.
#pragma once

#include <concepts>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct schedule_tag {};

namespace detail {
template <class T>
concept opts_into_schedule = requires {
  typename T::schedule_concept;
}
&&std::derived_from<typename T::schedule_concept, schedule_tag>;
template <class T>
concept schedules_steps = requires(const T& s, index step) {
  { s.learning_rate(step) } -> std::convertible_to<double>;
  { s.phase(step) } -> std::convertible_to<index>;
  { s.restarts_after(step) } -> std::convertible_to<bool>;
};
}  // namespace detail

/// A type T satisfies `Schedule` if:
/// 1. `T::schedule_concept` names `plare::schedule_tag`;
/// 2. `s.learning_rate(k)` is the learning rate of update k (0-based), a pure function of k, so
///    a resumed run needs no schedule state in its checkpoint;
/// 3. `s.phase(k)` is the phase of update k (0, 1, ...): CPL's schedule has a BC phase 0 and a
///    preference phase 1, and the algorithm decides what a phase means;
/// 4. `s.restarts_after(k)`: whether the optimizer forgets its state after update k (CPL
///    recreates Adam when its BC phase ends).
/// Models: `constant_schedule`, `two_phase_schedule` (CPL's), `cosine_schedule` (IQL's).
template <class T>
concept Schedule = detail::opts_into_schedule<T> && detail::schedules_steps<T>;

/// Entry-point check: one sentence per missing requirement.
template <class T>
consteval bool check_schedule() {
  static_assert(
      detail::opts_into_schedule<T>,
      "plare: Schedule requirement failed: add `using schedule_concept = plare::schedule_tag;`");
  static_assert(
      detail::schedules_steps<T>,
      "plare: Schedule requirement failed: add `double learning_rate(plare::index) const`, "
      "`plare::index phase(plare::index) const` and `bool restarts_after(plare::index) const`");
  return true;
}

PLARE_END_NAMESPACE

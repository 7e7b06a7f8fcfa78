// SPDX-License-Identifier: MIT
/// @file concepts/segment.hpp
/// @brief The `Segment` concept.
#pragma once

#include <concepts>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// Opt-in tag: `using segment_concept = plare::segment_tag;`.
struct segment_tag {};

namespace detail {
template <class S>
concept opts_into_segment = requires {
  typename S::segment_concept;
}
&&std::derived_from<typename S::segment_concept, segment_tag>;
template <class S>
concept has_real_scalar = requires {
  typename S::scalar_type;
}
&&Real<typename S::scalar_type>;
template <class S>
concept views_steps = requires(const S& s) {
  { s.length() } -> std::convertible_to<index>;
  { s.observations().cols() } -> std::convertible_to<index>;
  { s.actions().cols() } -> std::convertible_to<index>;
  { s.rewards().cols() } -> std::convertible_to<index>;
  { s.states().cols() } -> std::convertible_to<index>;
};
}  // namespace detail

/// A type S satisfies `Segment` if:
/// 1. `S::segment_concept` names `plare::segment_tag`;
/// 2. `S::scalar_type` is float or double;
/// 3. `s.length()` gives the number of steps L;
/// 4. `s.observations()` and `s.actions()` give D x L and A x L column-major Eigen expressions;
/// 5. `s.rewards()` gives a 1 x L expression (1 x 0 when there are none) and `s.states()` a
///    state_dim x L double expression (x 0 when there are none).
/// @code
/// struct my_segment {
///   using segment_concept = plare::segment_tag;
///   using scalar_type = float;
///   plare::index length() const;
///   Eigen::Map<const plare::matrix<float>> observations() const, actions() const, rewards() const;
///   Eigen::Map<const plare::matrix<double>> states() const;
/// };
/// @endcode
/// Shipped model: `segment_view<Scalar>`.
template <class S>
concept Segment =
    detail::opts_into_segment<S> && detail::has_real_scalar<S> && detail::views_steps<S>;

/// Entry-point check: one sentence per missing requirement.
template <class S>
consteval bool check_segment() {
  static_assert(
      detail::opts_into_segment<S>,
      "plare: Segment requirement failed: add `using segment_concept = plare::segment_tag;`");
  static_assert(detail::has_real_scalar<S>,
                "plare: Segment requirement failed: add `using scalar_type = float;` (or double)");
  static_assert(detail::views_steps<S>,
                "plare: Segment requirement failed: add `length()`, `observations()`, `actions()`, "
                "`rewards()` "
                "and `states()` (Eigen expressions with one column per step)");
  return true;
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file concepts/segment.hpp
/// @brief The `Segment` concept.
#pragma once

#include <concepts>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// A type S satisfies `Segment` if:
/// 1. `S::scalar_type` is float or double;
/// 2. `s.length()` gives the number of steps L;
/// 3. `s.observations()` and `s.actions()` give D x L and A x L column-major Eigen expressions;
/// 4. `s.rewards()` gives a 1 x L expression (1 x 0 when there are none) and `s.states()` a
///    state_dim x L double expression (x 0 when there are none).
/// @code
/// struct my_segment {
///   using scalar_type = float;
///   plare::index length() const;
///   Eigen::Map<const plare::matrix<float>> observations() const, actions() const, rewards() const;
///   Eigen::Map<const plare::matrix<double>> states() const;
/// };
/// @endcode
/// Shipped model: `segment_view<Scalar>`.
template <class S>
concept Segment = requires { typename S::scalar_type; } && Real<typename S::scalar_type> &&
                  requires(const S& s) {
                    { s.length() } -> std::convertible_to<index>;
                    { s.observations().cols() } -> std::convertible_to<index>;
                    { s.actions().cols() } -> std::convertible_to<index>;
                    { s.rewards().cols() } -> std::convertible_to<index>;
                    { s.states().cols() } -> std::convertible_to<index>;
                  };

PLARE_END_NAMESPACE

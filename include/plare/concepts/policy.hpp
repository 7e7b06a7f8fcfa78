// SPDX-License-Identifier: MIT
/// @file concepts/policy.hpp
/// @brief The `Policy` concept and its refinement `DifferentiablePolicy`.
#pragma once

#include <concepts>
#include <span>

#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct policy_tag {};

namespace detail {
template <class P>
concept opts_into_policy = requires {
  typename P::policy_concept;
}
&&std::derived_from<typename P::policy_concept, policy_tag>;
template <class P>
concept has_policy_dims = requires(const P& p) {
  typename P::scalar_type;
  requires Real<typename P::scalar_type>;
  { p.observation_dim() } -> std::convertible_to<index>;
  { p.action_dim() } -> std::convertible_to<index>;
};
template <class P>
concept acts = has_policy_dims<P> &&
    requires(const P& p, const_matrix_ref<typename P::scalar_type> obs,
             matrix_ref<typename P::scalar_type> out) {
  {p.act(obs, out)};
};
}  // namespace detail

/// A type P satisfies `Policy` if:
/// 1. `P::policy_concept` names `plare::policy_tag`;
/// 2. `P::scalar_type` is float or double, `p.observation_dim()` and `p.action_dim()` give D, A;
/// 3. `p.act(obs, out)` (const) writes the deterministic evaluation action for each column of
///    the D x N `obs` into the A x N `out`: no dropout, no noise, actions in [-1, 1].
/// @see DifferentiablePolicy
template <class P>
concept Policy = detail::opts_into_policy<P> && detail::acts<P>;

/// A `Policy` trained by gradient: its parameters are one contiguous vector.
/// 1. `p.parameters()` gives a `std::span<scalar_type>` over all parameters;
/// 2. `p.forward_train(obs, g)` runs the training-mode forward pass (dropout masks drawn from
///    `g`) on D x N `obs`, keeps what backward needs, and returns the A x N means;
/// 3. `p.backward(d_out, grad)` takes dLoss/dmeans (A x N) and writes dLoss/dparameters into
///    `grad` (same size as `parameters()`).
template <class P>
concept DifferentiablePolicy = Policy<P> &&
    requires(P& p, const_matrix_ref<typename P::scalar_type> x, rng& g,
             std::span<typename P::scalar_type> grad) {
  { p.parameters() } -> std::same_as<std::span<typename P::scalar_type>>;
  { p.forward_train(x, g) } -> std::convertible_to<const matrix<typename P::scalar_type>&>;
  {p.backward(x, grad)};
};

template <class P>
consteval bool check_policy() {
  static_assert(
      detail::opts_into_policy<P>,
      "plare: Policy requirement failed: add `using policy_concept = plare::policy_tag;`");
  static_assert(detail::has_policy_dims<P>,
                "plare: Policy requirement failed: add `scalar_type` (float or double), "
                "`observation_dim()` and `action_dim()`");
  static_assert(detail::acts<P>,
                "plare: Policy requirement failed: add `void act(plare::const_matrix_ref<S> obs, "
                "plare::matrix_ref<S> actions) const`");
  return true;
}

PLARE_END_NAMESPACE

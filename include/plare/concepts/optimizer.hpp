// SPDX-License-Identifier: MIT
/// @file concepts/optimizer.hpp
/// @brief The `Optimizer` concept: updates a flat parameter vector from its gradient.
#pragma once

#include <concepts>
#include <span>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct optimizer_tag {};

namespace detail {
template <class O>
concept opts_into_optimizer = requires {
  typename O::optimizer_concept;
}
&&std::derived_from<typename O::optimizer_concept, optimizer_tag>;
template <class O, class S>
concept steps_parameters = requires(O& o, std::span<S> params, std::span<const S> grad) {
  {o.step(params, grad)};
};
template <class O>
concept resets_and_schedules = requires(O& o, double lr) {
  {o.reset()};
  {o.set_learning_rate(lr)};
};
}  // namespace detail

/// A type O satisfies `Optimizer<O, S>` if:
/// 1. `O::optimizer_concept` names `plare::optimizer_tag`;
/// 2. `o.step(params, grad)` updates `params` in place from `grad` (same size), allocating
///    nothing after the first call;
/// 3. `o.reset()` forgets its state (moments, step count): CPL recreates Adam after BC;
/// 4. `o.set_learning_rate(lr)` sets the rate of the next step (schedules live outside).
/// @code
/// struct my_sgd {
///   using optimizer_concept = plare::optimizer_tag;
///   double lr = 1e-3;
///   void step(std::span<float> p, std::span<const float> g) { for (std::size_t i = 0; i <
///   p.size(); ++i) p[i] -= lr * g[i]; } void reset() {} void set_learning_rate(double r) { lr = r;
///   }
/// };
/// @endcode
template <class O, class S>
concept Optimizer = Real<S> && detail::opts_into_optimizer<O> && detail::steps_parameters<O, S> &&
    detail::resets_and_schedules<O>;

/// Entry-point check: one sentence per missing requirement.
template <class O, class S>
consteval bool check_optimizer() {
  static_assert(Real<S>,
                "plare: Optimizer requirement failed: the scalar type must be float or double");
  static_assert(
      detail::opts_into_optimizer<O>,
      "plare: Optimizer requirement failed: add `using optimizer_concept = plare::optimizer_tag;`");
  static_assert(detail::steps_parameters<O, S>,
                "plare: Optimizer requirement failed: add `void step(std::span<S> params, "
                "std::span<const S> grad)`");
  static_assert(detail::resets_and_schedules<O>,
                "plare: Optimizer requirement failed: add `void reset()` and `void "
                "set_learning_rate(double)`");
  return true;
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file concepts/algorithm.hpp
/// @brief The `Algorithm` concept: what a trainer runs for one update of a policy (CPL, BC, and
///        the baselines' SFT, IQL and reward-model training).
#pragma once

#include <concepts>

#include "plare/concepts/optimizer.hpp"
#include "plare/concepts/policy.hpp"
#include "plare/train/step.hpp"

PLARE_BEGIN_NAMESPACE

struct algorithm_tag {};

namespace detail {
template <class A>
concept opts_into_algorithm = requires {
  typename A::algorithm_concept;
}
&&std::derived_from<typename A::algorithm_concept, algorithm_tag>;
template <class A, class P, class O>
concept updates_policy = requires(A& a, P& p, O& o, const step_context& c) {
  { a.update(p, o, c) } -> std::same_as<step_stats>;
};
template <class A, class P>
concept keeps_state = requires(A& a, const A& ca, P& p, trainer_state& out, const trainer_state& in,
                               const step_context& at, index phase) {
  {ca.save_state(out)};
  {a.restore_state(in, p, at)};
  { ca.phase_name(phase) } -> std::convertible_to<const char*>;
};
}  // namespace detail

/// A type A satisfies `Algorithm<A, P, O>` for a `DifferentiablePolicy` P and an `Optimizer` O if:
/// 1. `A::algorithm_concept` names `plare::algorithm_tag`;
/// 2. `a.update(policy, optimizer, ctx)` runs update `ctx.step` in phase `ctx.phase`: it draws
///    its batch, computes the gradient of its loss, and steps `optimizer` (whose learning rate the
///    trainer has set to `ctx.lr`) on `policy.parameters()`; an algorithm with networks of its own
///    (IQL's critics) updates them here too. Returns the update's `step_stats`; allocates nothing
///    after the first call;
/// 3. `a.save_state(st)` writes its resumable state (sampler position, chosen temperature) into a
///    `trainer_state`, and `a.restore_state(st, policy, at)` takes it back (`at`: the context of
///    the update `st.step` that comes next: its phase and where that phase began; no dropout);
/// 4. `a.phase_name(k)` names phase k for logs ("bc", "cpl").
template <class A, class P, class O>
concept Algorithm = detail::opts_into_algorithm<A> && DifferentiablePolicy<P> &&
    Optimizer<O, typename P::scalar_type> && detail::updates_policy<A, P, O> &&
    detail::keeps_state<A, P>;

/// Entry-point check: one sentence per missing requirement.
template <class A, class P, class O>
consteval bool check_algorithm() {
  static_assert(
      detail::opts_into_algorithm<A>,
      "plare: Algorithm requirement failed: add `using algorithm_concept = plare::algorithm_tag;`");
  static_assert(detail::updates_policy<A, P, O>,
                "plare: Algorithm requirement failed: add `plare::step_stats update(Policy&, "
                "Optimizer&, const "
                "plare::step_context&)`");
  static_assert(detail::keeps_state<A, P>,
                "plare: Algorithm requirement failed: add `void save_state(plare::trainer_state&) "
                "const`, `void "
                "restore_state(const plare::trainer_state&, Policy&, const plare::step_context&)` "
                "and `const char* phase_name(plare::index) const`");
  return true;
}

PLARE_END_NAMESPACE

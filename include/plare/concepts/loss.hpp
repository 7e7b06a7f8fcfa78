// SPDX-License-Identifier: MIT
/// @file concepts/loss.hpp
/// @brief The `PreferenceLoss` concept: a loss on the policy's per-step log-likelihoods.
#pragma once

#include <concepts>
#include <span>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct preference_loss_tag {};

namespace detail {
template <class L>
concept opts_into_preference_loss = requires {
  typename L::preference_loss_concept;
}
&&std::derived_from<typename L::preference_loss_concept, preference_loss_tag>;
template <class L, class S>
concept scores_preferences = requires(const L& l, const_matrix_ref<S> logp, std::span<const S> y,
                                      std::span<const S> w, matrix_ref<S> d_logp) {
  { l.value_and_gradient(logp, y, w, d_logp) } -> std::convertible_to<S>;
};
}  // namespace detail

/// A type L satisfies `PreferenceLoss<L, S>` if:
/// 1. `L::preference_loss_concept` names `plare::preference_loss_tag`;
/// 2. `l.value_and_gradient(logp, y, w, d_logp)` takes the per-step log-likelihoods of a batch
///    of B pairs as an L x 2B matrix (column k < B: first segment of pair k, column B + k: its
///    second segment), the targets y (B, y = 1: second preferred) and weights w (B), writes
///    dLoss/dlogp into `d_logp` (L x 2B) and returns the loss value. The value is the batch
///    mean over all B pairs, weight-0 pairs included in the denominator.
/// @code
/// struct my_loss {
///   using preference_loss_concept = plare::preference_loss_tag;
///   float value_and_gradient(plare::const_matrix_ref<float> logp, std::span<const float> y,
///                            std::span<const float> w, plare::matrix_ref<float> d_logp) const;
/// };
/// @endcode
template <class L, class S>
concept PreferenceLoss =
    Real<S> && detail::opts_into_preference_loss<L> && detail::scores_preferences<L, S>;

/// Entry-point check: one sentence per missing requirement.
template <class L, class S>
consteval bool check_preference_loss() {
  static_assert(
      Real<S>, "plare: PreferenceLoss requirement failed: the scalar type must be float or double");
  static_assert(detail::opts_into_preference_loss<L>,
                "plare: PreferenceLoss requirement failed: add `using preference_loss_concept = "
                "plare::preference_loss_tag;`");
  static_assert(detail::scores_preferences<L, S>,
                "plare: PreferenceLoss requirement failed: add `S "
                "value_and_gradient(plare::const_matrix_ref<S> logp, "
                "std::span<const S> y, std::span<const S> w, plare::matrix_ref<S> d_logp) const`");
  return true;
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file concepts/pair_sampler.hpp
/// @brief The `PairSampler` concept: which segment pairs a labelling run asks about.
#pragma once

#include <concepts>
#include <string>

#include "plare/core/dataset.hpp"
#include "plare/core/segment.hpp"

PLARE_BEGIN_NAMESPACE

struct pair_sampler_tag {};

namespace detail {
template <class P>
concept opts_into_pair_sampler = requires {
  typename P::pair_sampler_concept;
}
&&std::derived_from<typename P::pair_sampler_concept, pair_sampler_tag>;
template <class P>
concept names_pair_sampler = requires(const P& p) {
  { p.name() } -> std::convertible_to<std::string>;
};
template <class P, class Scalar>
concept samples_pairs = requires(const P& p, const trajectory_dataset<Scalar>& ds, index k) {
  { p.pair(ds, k) } -> std::same_as<pair_ref>;
};
}  // namespace detail

/// A type P satisfies `PairSampler<P, Scalar>` if:
/// 1. `P::pair_sampler_concept` names `plare::pair_sampler_tag`;
/// 2. `p.name()` describes it and everything its pairs depend on (stored with the labels: a
///    store is resumed only by a sampler of the same name);
/// 3. `p.pair(ds, k)` (const) returns pair k for a `trajectory_dataset<Scalar>`, the same pair
///    every time it is asked, whatever was asked before (runs are resumed and concurrent).
/// @code
/// struct first_two {
///   using pair_sampler_concept = plare::pair_sampler_tag;
///   std::string name() const { return "first-two"; }
///   template <plare::Real S>
///   plare::pair_ref pair(const plare::trajectory_dataset<S>&, plare::index) const {
///     return {{0, 0, 10}, {1, 0, 10}};
///   }
/// };
/// @endcode
template <class P, class Scalar>
concept PairSampler = Real<Scalar> && detail::opts_into_pair_sampler<P> &&
    detail::names_pair_sampler<P> && detail::samples_pairs<P, Scalar>;

template <class P, class Scalar>
consteval bool check_pair_sampler() {
  static_assert(detail::opts_into_pair_sampler<P>,
                "plare: PairSampler requirement failed: add `using pair_sampler_concept = "
                "plare::pair_sampler_tag;`");
  static_assert(detail::names_pair_sampler<P>,
                "plare: PairSampler requirement failed: add `std::string name() const`");
  static_assert(detail::samples_pairs<P, Scalar>,
                "plare: PairSampler requirement failed: add `plare::pair_ref pair(const "
                "plare::trajectory_dataset<Scalar>&, plare::index k) const`");
  return true;
}

PLARE_END_NAMESPACE

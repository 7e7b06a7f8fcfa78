// SPDX-License-Identifier: MIT
/// @file label/samplers.hpp
/// @brief `any_pair_sampler<Scalar>` (any `PairSampler`, chosen at run time) and the pair-sampler
///        registry: "uniform" (pair k from stream k of the seed) and "cpl" (CPL's fixed layout,
///        segment i against i + N).
#pragma once

#include <memory>
#include <string>
#include <utility>

#include "plare/core/registry.hpp"
#include "plare/label/run.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `PairSampler<·, Scalar>`. One virtual call per pair, next to a teacher request.
template <Real Scalar>
class any_pair_sampler {
 public:
  using pair_sampler_concept = pair_sampler_tag;

  template <class P>
  requires(!std::same_as<std::remove_cvref_t<P>, any_pair_sampler>) explicit any_pair_sampler(P p) {
    static_assert(check_pair_sampler<P, Scalar>());
    if constexpr (PairSampler<P, Scalar>) impl_ = std::make_shared<model<P>>(std::move(p));
  }
  std::string name() const { return impl_->name(); }
  pair_ref pair(const trajectory_dataset<Scalar>& ds, index k) const { return impl_->pair(ds, k); }

 private:
  struct base {
    virtual ~base() = default;
    virtual std::string name() const = 0;
    virtual pair_ref pair(const trajectory_dataset<Scalar>&, index) const = 0;
  };
  template <class P>
  struct model final : base {
    explicit model(P x) : p(std::move(x)) {}
    std::string name() const override { return p.name(); }
    pair_ref pair(const trajectory_dataset<Scalar>& ds, index k) const override {
      return p.pair(ds, k);
    }
    P p;
  };
  std::shared_ptr<const base> impl_;
};

/// What a pair-sampler factory gets beside its options.
template <Real Scalar>
struct pair_sampler_context {
  const trajectory_dataset<Scalar>& dataset;
  index pairs;  ///< N
  index segment_length;
  std::uint64_t seed;
};

template <Real Scalar>
using pair_sampler_registry =
    registry<any_pair_sampler<Scalar>(const pair_sampler_context<Scalar>&)>;

/// Adds the shipped samplers: uniform and cpl.
template <Real Scalar>
void register_pair_samplers(pair_sampler_registry<Scalar>& r) {
  r.add({"uniform",
         "uniform random pairs; pair k comes from stream k of the seed (resumable, N may grow)",
         {},
         [](const option_values&, const pair_sampler_context<Scalar>& c) {
           uniform_pair_sampler u{c.segment_length, c.seed};
           u.pair(c.dataset, 0);  // fails now, with the dataset's message, if segments do not fit
           return any_pair_sampler<Scalar>(u);
         }});
  r.add({"cpl",
         "CPL's fixed layout: 2N segments drawn once from the seed, segment i against i + N",
         {},
         [](const option_values&, const pair_sampler_context<Scalar>& c) {
           rng g(c.seed);
           return any_pair_sampler<Scalar>(
               fixed_pair_sampler{sample_cpl_pairs(c.dataset, c.pairs, c.segment_length, g)});
         }});
}

/// A registry holding the shipped samplers.
template <Real Scalar>
pair_sampler_registry<Scalar> builtin_pair_samplers() {
  pair_sampler_registry<Scalar> r("pair sampler", "layout");
  register_pair_samplers(r);
  return r;
}

PLARE_END_NAMESPACE

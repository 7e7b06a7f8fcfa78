// SPDX-License-Identifier: MIT
/// @file label/samplers.hpp
/// @brief The shipped pair samplers (`uniform_pair_sampler`, `fixed_pair_sampler`),
///        `any_pair_sampler<Scalar>` (any `PairSampler`, chosen at run time) and the pair-sampler
///        registry: "uniform" (pair k from stream k of the seed) and "cpl" (CPL's fixed layout,
///        segment i against i + N).
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "plare/concepts/pair_sampler.hpp"
#include "plare/core/error.hpp"
#include "plare/core/registry.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/sampling.hpp"
#include "plare/label/crc32c.hpp"

PLARE_BEGIN_NAMESPACE

// ------------------------------------------------------------------------------------------
// pair samplers

/// Pair k is two segments drawn (as CPL draws them, `sample_segments`) from stream k of `seed`:
/// any pair can be produced alone, so a resumed or concurrent run sees the same pairs, and a
/// later run with a larger N keeps the first N pairs and asks only the new ones.
struct uniform_pair_sampler {
  using pair_sampler_concept = pair_sampler_tag;
  index segment_length = 64;
  std::uint64_t seed = 0;

  std::string name() const {
    return "uniform(length=" + std::to_string(segment_length) + ",seed=" + std::to_string(seed) +
           ")";
  }
  template <Real Scalar>
  pair_ref pair(const trajectory_dataset<Scalar>& ds, index k) const {
    rng g = rng::stream(seed ^ 0x5A17E5A3D0C0FFEEull, static_cast<std::uint64_t>(k));
    const auto s = sample_segments(ds, 2, segment_length, g);
    return {s[0], s[1]};
  }
};

/// A given list of pairs (e.g. CPL's fixed layout from `sample_cpl_pairs`); its name carries a
/// checksum of the list so a store cannot be resumed with other pairs.
struct fixed_pair_sampler {
  using pair_sampler_concept = pair_sampler_tag;
  std::vector<pair_ref> pairs;

  std::string name() const {
    std::vector<std::int64_t> flat;
    flat.reserve(pairs.size() * 6);
    for (const auto& p : pairs)
      for (const auto* s : {&p.first, &p.second})
        flat.insert(flat.end(),
                    {static_cast<std::int64_t>(s->episode), static_cast<std::int64_t>(s->start),
                     static_cast<std::int64_t>(s->length)});
    char buf[16];
    std::snprintf(buf, sizeof buf, "%08x",
                  detail::crc32c(flat.data(), flat.size() * sizeof(std::int64_t)));
    return "fixed(n=" + std::to_string(pairs.size()) + ",crc32c=" + buf + ")";
  }
  template <Real Scalar>
  pair_ref pair(const trajectory_dataset<Scalar>&, index k) const {
    if (k < 0 || k >= static_cast<index>(pairs.size()))
      throw usage_error("pairs", "pair " + std::to_string(k) + " requested, the fixed list has " +
                                     std::to_string(pairs.size()));
    return pairs[static_cast<std::size_t>(k)];
  }
};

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

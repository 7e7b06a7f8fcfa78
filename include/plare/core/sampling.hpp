// SPDX-License-Identifier: MIT
/// @file core/sampling.hpp
/// @brief Segment and pair sampling: uniform random pairs, and CPL's fixed layout (segment i is
///        paired with segment i + N, algorithm.md C.3).
#pragma once

#include <algorithm>
#include <vector>

#include "plare/core/rng.hpp"
#include "plare/core/segment.hpp"

PLARE_BEGIN_NAMESPACE

/// Samples `count` segments of `length` steps as CPL does (algorithm.md C.2 step 3): an episode
/// with probability proportional to its number of valid starts, then a uniform start; with
/// replacement; segments never cross an episode end. Episodes shorter than `length` are never
/// picked. Deterministic given `g`.
/// @throws usage_error if no episode has `length` steps.
template <Real Scalar>
std::vector<segment_ref> sample_segments(const trajectory_dataset<Scalar>& ds, index count,
                                         index length, rng& g) {
  // lazy messages: the uniform pair sampler calls this once per pair
  detail::require(count >= 0, "count",
                  [&] { return "must be >= 0, got " + std::to_string(count); });
  detail::require(length > 0, "segment_length",
                  [&] { return "must be positive, got " + std::to_string(length); });
  // cumulative valid-start counts, one per episode
  std::vector<index> cum(static_cast<std::size_t>(ds.episode_count()));
  index total = 0, longest = 0;
  for (index e = 0; e < ds.episode_count(); ++e) {
    const index T = ds.episode(e).length;
    longest = std::max(longest, T);
    total += std::max<index>(0, T - length + 1);
    cum[static_cast<std::size_t>(e)] = total;
  }
  if (total == 0)
    throw usage_error("segment_length", "segments of " + std::to_string(length) +
                                            " steps do not fit in any episode (longest has " +
                                            std::to_string(longest) + " steps)");
  std::vector<segment_ref> out;
  out.reserve(static_cast<std::size_t>(count));
  for (index i = 0; i < count; ++i) {
    const auto k = static_cast<index>(uniform_index(g, static_cast<std::uint64_t>(total)));
    const auto it = std::upper_bound(cum.begin(), cum.end(), k);
    const auto e = static_cast<index>(it - cum.begin());
    const index before = e == 0 ? 0 : cum[static_cast<std::size_t>(e) - 1];
    out.push_back({e, k - before, length});
  }
  return out;
}

/// `count` uniformly random pairs of independently sampled segments.
template <Real Scalar>
std::vector<pair_ref> sample_uniform_pairs(const trajectory_dataset<Scalar>& ds, index count,
                                           index length, rng& g) {
  auto segs = sample_segments(ds, 2 * count, length, g);
  std::vector<pair_ref> out;
  out.reserve(static_cast<std::size_t>(count));
  for (index i = 0; i < count; ++i)
    out.push_back(
        {segs[static_cast<std::size_t>(2 * i)], segs[static_cast<std::size_t>(2 * i + 1)]});
  return out;
}

/// CPL's fixed comparison layout: 2N segments, segment i compared with segment i + N.
/// @throws usage_error if the number of segments is odd.
inline std::vector<pair_ref> cpl_fixed_pairs(const std::vector<segment_ref>& segments) {
  detail::require(segments.size() % 2 == 0, "segments",
                  "CPL's layout pairs i with i + N and needs an even count, got " +
                      std::to_string(segments.size()));
  const std::size_t n = segments.size() / 2;
  std::vector<pair_ref> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back({segments[i], segments[i + n]});
  return out;
}

/// Samples 2N segments as CPL does and pairs them in CPL's fixed layout.
template <Real Scalar>
std::vector<pair_ref> sample_cpl_pairs(const trajectory_dataset<Scalar>& ds, index count,
                                       index length, rng& g) {
  return cpl_fixed_pairs(sample_segments(ds, 2 * count, length, g));
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file train/batch.hpp
/// @brief The epoch sampler and the batch gather: B labelled pairs into D x (2*B*L) observation and
/// A x (2*B*L) action matrices.
///
/// Batch layout (core/types.hpp): column k*L + t is step t of segment k; segments 0..B-1 are the
/// first members of the pairs, B..2B-1 the second members. Each segment is contiguous in the
/// dataset and in the batch, so the gather is one memcpy per segment and field, into buffers
/// allocated once.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/core/preference.hpp"
#include "plare/core/rng.hpp"
#include "plare/filter/label_filters.hpp"
#include "plare/loss/likelihood.hpp"

PLARE_BEGIN_NAMESPACE

/// Epochs of random permutations of [0, n), cut into batches of B; the tail of an epoch that
/// does not fill a batch is skipped, so every batch has the same shape. The permutation of epoch
/// e comes from `rng::stream(seed, e)`: the whole state is (epoch, cursor), which a checkpoint
/// stores and a resumed run recomputes.
class epoch_sampler {
 public:
  epoch_sampler() = default;
  /// @throws usage_error `batch` if B is not in [1, n].
  epoch_sampler(index n, index batch, std::uint64_t seed) : n_(n), b_(batch), seed_(seed) {
    if (!(n > 0)) [[unlikely]]
      throw usage_error("pairs", "there are no training pairs");
    if (!(batch > 0)) [[unlikely]]
      throw usage_error("batch", "must be positive, got " + std::to_string(batch));
    if (!(batch <= n)) [[unlikely]]
      throw usage_error("batch", std::to_string(batch) + " pairs per batch is more than the " +
                                     std::to_string(n) + " training pairs in the dataset");
    perm_.resize(static_cast<std::size_t>(n));
    shuffle();
  }
  /// The next B pair indices.
  std::span<const index> next() {
    if (cursor_ + b_ > n_) {
      ++epoch_;
      cursor_ = 0;
      shuffle();
    }
    const std::span<const index> s(perm_.data() + cursor_, static_cast<std::size_t>(b_));
    cursor_ += b_;
    return s;
  }
  std::int64_t epoch() const noexcept { return epoch_; }
  index cursor() const noexcept { return cursor_; }
  void restore(std::int64_t epoch, index cursor) {
    if (!(epoch >= 0 && cursor >= 0 && cursor <= n_)) [[unlikely]]
      throw usage_error("sampler", "state out of range");
    epoch_ = epoch;
    cursor_ = cursor;
    shuffle();
  }

 private:
  void shuffle() {
    rng g = rng::stream(seed_, static_cast<std::uint64_t>(epoch_));
    for (index i = 0; i < n_; ++i) perm_[static_cast<std::size_t>(i)] = i;
    for (index i = n_ - 1; i > 0; --i) {  // Fisher-Yates
      const auto j = static_cast<index>(uniform_index(g, static_cast<std::uint64_t>(i + 1)));
      std::swap(perm_[static_cast<std::size_t>(i)], perm_[static_cast<std::size_t>(j)]);
    }
  }
  index n_ = 0, b_ = 0;
  std::uint64_t seed_ = 0;
  std::int64_t epoch_ = 0;
  index cursor_ = 0;
  std::vector<index> perm_;
};

/// Gathers batches of training pairs from a dataset into preallocated matrices.
/// The dataset must outlive the gatherer. Actions are clipped to +-(1 - 1e-5) once, at
/// construction (CPL clips when it loads the data), so a gather is pure copying.
template <Real S>
class pair_batch {
 public:
  /// @throws usage_error if pairs are empty, of differing lengths, outside their episodes, or
  ///         `batch` exceeds their number.
  pair_batch(const trajectory_dataset<S>& ds, const std::vector<training_pair>& pairs, index batch)
      : ds_(&ds), pairs_(&pairs), b_(batch) {
    if (pairs.empty()) [[unlikely]]
      throw usage_error("labels", "there are no training pairs (all were filtered out?)");
    if (!(batch > 0)) [[unlikely]]
      throw usage_error("batch", "must be positive, got " + std::to_string(batch));
    if (!(batch <= static_cast<index>(pairs.size()))) [[unlikely]]
      throw usage_error("batch", std::to_string(batch) + " pairs per batch is more than the " +
                                     std::to_string(pairs.size()) +
                                     " training pairs in the dataset");
    l_ = pairs.front().pair.first.length;
    begins_.reserve(2 * pairs.size());
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const auto& p = pairs[i].pair;
      for (const segment_ref* s : {&p.first, &p.second}) {
        if (auto bad = detail::check_segment_ref(ds, *s)) [[unlikely]]
          throw usage_error("labels", "pair " + std::to_string(i) + ": " + bad.what);
        if (!(s->length == l_)) [[unlikely]]
          throw usage_error("labels", "pair " + std::to_string(i) + " has a segment of " +
                                          std::to_string(s->length) +
                                          " steps; all segments must have the same length (" +
                                          std::to_string(l_) + ")");
        begins_.push_back(ds.episode(s->episode).begin + s->start);
      }
      const double y = pairs[i].y, w = pairs[i].weight;
      if (!(y >= 0 && y <= 1)) [[unlikely]]
        throw usage_error("labels", "pair " + std::to_string(i) + " has target " +
                                        std::to_string(y) + " outside [0, 1]");
      if (!(w >= 0)) [[unlikely]]
        throw usage_error("labels", "pair " + std::to_string(i) + " has a negative weight");
    }
    clipped_.resize(static_cast<std::size_t>(ds.actions().size()));
    Eigen::Map<matrix<S>> c(clipped_.data(), ds.action_dim(), ds.step_count());
    c = ds.actions();
    clip_actions<S>(c);
    const index n = 2 * b_ * l_;
    obs.resize(ds.observation_dim(), n);
    act.resize(ds.action_dim(), n);
    y.resize(static_cast<std::size_t>(b_));
    w.resize(static_cast<std::size_t>(b_));
  }

  index batch_size() const noexcept { return b_; }
  index segment_length() const noexcept { return l_; }
  index pair_count() const noexcept { return static_cast<index>(pairs_->size()); }

  /// Fills `obs`, `act`, `y`, `w` with the pairs `idx` (B indices into the training pairs).
  void gather(std::span<const index> idx) {
    if (!(static_cast<index>(idx.size()) == b_)) [[unlikely]]
      throw usage_error("batch", "gather needs exactly B indices");
    const index d = ds_->observation_dim(), a = ds_->action_dim();
    const S* src_obs = ds_->observations().data();
    const S* src_act = clipped_.data();
    const auto seg_obs = static_cast<std::size_t>(d * l_),
               seg_act = static_cast<std::size_t>(a * l_);
    for (index k = 0; k < b_; ++k) {
      const auto p = static_cast<std::size_t>(idx[static_cast<std::size_t>(k)]);
      for (int m = 0; m < 2; ++m) {
        const index slot = m == 0 ? k : b_ + k;
        const index begin = begins_[2 * p + static_cast<std::size_t>(m)];
        std::memcpy(obs.data() + slot * d * l_, src_obs + begin * d, seg_obs * sizeof(S));
        std::memcpy(act.data() + slot * a * l_, src_act + begin * a, seg_act * sizeof(S));
      }
      y[static_cast<std::size_t>(k)] = static_cast<S>((*pairs_)[p].y);
      w[static_cast<std::size_t>(k)] = static_cast<S>((*pairs_)[p].weight);
    }
  }

  matrix<S> obs;  ///< D x 2BL
  matrix<S> act;  ///< A x 2BL, clipped
  std::vector<S> y, w;

 private:
  const trajectory_dataset<S>* ds_;
  const std::vector<training_pair>* pairs_;
  index b_ = 0, l_ = 0;
  std::vector<index> begins_;  ///< global first step of each pair's first and second segment
  std::vector<S> clipped_;
};

PLARE_END_NAMESPACE

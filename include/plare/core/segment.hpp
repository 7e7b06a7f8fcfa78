// SPDX-License-Identifier: MIT
/// @file core/segment.hpp
/// @brief Segments: L consecutive steps inside one episode, as plain indices (`segment_ref`,
///        what is stored on disk) and as a non-owning view into a dataset (`segment_view`).
#pragma once

#include <string>

#include "plare/concepts/segment.hpp"
#include "plare/core/dataset.hpp"

PLARE_BEGIN_NAMESPACE

/// A segment by position: episode id, first step within the episode, length.
struct segment_ref {
  index episode = 0;
  index start = 0;
  index length = 0;
  friend constexpr bool operator==(const segment_ref&, const segment_ref&) = default;
};

/// Two segments compared by a teacher; the label's y = 1 means `second` is preferred.
struct pair_ref {
  segment_ref first;
  segment_ref second;
  friend constexpr bool operator==(const pair_ref&, const pair_ref&) = default;
};

namespace detail {
inline std::string describe(const segment_ref& s) {
  return "segment (episode " + std::to_string(s.episode) + ", start " + std::to_string(s.start) +
         ", length " + std::to_string(s.length) + ")";
}
}  // namespace detail

namespace detail {
/// What is wrong with `s` in `ds` (the field, the reason), or nothing: the message is built only
/// for a bad segment, since segment views are made per batch.
struct segment_problem {
  const char* field = nullptr;
  std::string what;
  explicit operator bool() const noexcept { return field != nullptr; }
};
template <Real Scalar>
segment_problem check_segment_ref(const trajectory_dataset<Scalar>& ds, const segment_ref& s) {
  if (s.episode < 0 || s.episode >= ds.episode_count()) [[unlikely]]
    return {"segment.episode",
            describe(s) + ": the dataset has " + std::to_string(ds.episode_count()) + " episodes"};
  const index T = ds.episode(s.episode).length;
  if (s.length <= 0) [[unlikely]]
    return {"segment.length", describe(s) + ": length must be positive"};
  if (s.length > T) [[unlikely]]
    return {"segment.length",
            describe(s) + " is longer than its episode (" + std::to_string(T) + " steps)"};
  if (s.start < 0 || s.start + s.length > T) [[unlikely]]
    return {"segment.start",
            describe(s) + " runs past the end of its episode (" + std::to_string(T) + " steps)"};
  return {};
}
}  // namespace detail

/// Throws usage_error unless `s` lies inside its episode of `ds`.
template <Real Scalar>
void validate_segment(const trajectory_dataset<Scalar>& ds, const segment_ref& s) {
  if (auto p = detail::check_segment_ref(ds, s)) [[unlikely]]
    throw usage_error(p.field, p.what);
}

/// A non-owning view of L consecutive steps of one episode; models `Segment`.
/// The dataset must outlive the view.
template <Real Scalar>
class segment_view {
 public:
  using segment_concept = segment_tag;
  using scalar_type = Scalar;
  using const_map = Eigen::Map<const matrix<Scalar>>;
  using const_state_map = Eigen::Map<const matrix<double>>;

  /// @throws usage_error if `ref` does not lie inside its episode.
  segment_view(const trajectory_dataset<Scalar>& ds, segment_ref ref) : ds_(&ds), ref_(ref) {
    validate_segment(ds, ref);
    begin_ = ds.episode(ref.episode).begin + ref.start;
  }

  const segment_ref& ref() const noexcept { return ref_; }
  index episode() const noexcept { return ref_.episode; }
  index start() const noexcept { return ref_.start; }
  index length() const noexcept { return ref_.length; }
  /// Global step index of the first step in the dataset's storage.
  index global_begin() const noexcept { return begin_; }
  const trajectory_dataset<Scalar>& dataset() const noexcept { return *ds_; }

  /// observation_dim x L
  const_map observations() const {
    return {ds_->observations().data() + begin_ * ds_->observation_dim(), ds_->observation_dim(),
            ref_.length};
  }
  /// action_dim x L
  const_map actions() const {
    return {ds_->actions().data() + begin_ * ds_->action_dim(), ds_->action_dim(), ref_.length};
  }
  /// 1 x L (1 x 0 when the dataset has no rewards)
  const_map rewards() const {
    return {ds_->rewards().data() + (ds_->has_rewards() ? begin_ : 0), 1,
            ds_->has_rewards() ? ref_.length : 0};
  }
  /// state_dim x L (state_dim x 0 when the dataset has no states)
  const_state_map states() const {
    return {ds_->states().data() + (ds_->has_states() ? begin_ * ds_->state_dim() : 0),
            ds_->state_dim(), ds_->has_states() ? ref_.length : 0};
  }

 private:
  const trajectory_dataset<Scalar>* ds_;
  segment_ref ref_;
  index begin_ = 0;
};

PLARE_END_NAMESPACE

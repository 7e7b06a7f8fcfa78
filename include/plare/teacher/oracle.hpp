// SPDX-License-Identifier: MIT
/// @file teacher/oracle.hpp
/// @brief The ground-truth oracle: labels a pair by comparing a per-segment score, with ties
///        within a tolerance labelled equal. Two shipped scores: the partial return and the
///        agreement with a reference policy.
#pragma once

#include <cmath>
#include <concepts>
#include <string>
#include <utility>

#include "plare/concepts/policy.hpp"
#include "plare/concepts/teacher.hpp"
#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE

/// Score = the segment's partial return, the sum of its true rewards (algorithm.md C.2's
/// `partial_return`). Needs a dataset with rewards.
struct partial_return {
  template <Segment S>
  double operator()(const S& s) const {
    if (s.rewards().cols() != s.length())
      throw usage_error(
          "score", "the partial-return score needs per-step rewards, and the dataset has none");
    return static_cast<double>(s.rewards().sum());
  }
  std::string name() const { return "return"; }
};

/// Score = minus the summed squared difference between the segment's actions and a reference
/// policy's actions at the same observations: a regret-like score, highest (0) for segments that
/// act as the reference would. `Reference` is a `Policy` (batched `act`) or a callable
/// `void(const_vector_ref<double> obs, vector_ref<double> action)` such as a scripted expert.
template <class Reference>
struct reference_agreement {
  Reference reference;
  std::string reference_name = "reference";

  template <Segment S>
  double operator()(const S& s) const {
    using T = typename S::scalar_type;
    const auto obs = s.observations();
    const auto act = s.actions();
    if constexpr (Policy<Reference>) {
      using P = typename Reference::scalar_type;
      matrix<P> o = obs.template cast<P>();
      matrix<P> out(act.rows(), act.cols());
      reference.act(o, out);
      return -static_cast<double>(
          (out.template cast<double>() - act.template cast<double>()).squaredNorm());
    } else {
      vector<double> o(obs.rows()), a(act.rows());
      double total = 0;
      for (index t = 0; t < s.length(); ++t) {
        o = obs.col(t).template cast<double>();
        reference(o, a);
        total += (a - act.col(t).template cast<double>()).squaredNorm();
      }
      (void)sizeof(T);
      return -total;
    }
  }
  std::string name() const { return "agreement(" + reference_name + ")"; }
};

template <class Reference>
reference_agreement(Reference, std::string) -> reference_agreement<Reference>;

/// The oracle teacher over a score callable `Score` (`double operator()(const Segment&)` and
/// `std::string name()`). Higher score is better; |s2 - s1| <= tolerance is equal. Models
/// `ScoredTeacher`; thread-safe when the score is (both shipped scores are).
template <class Score>
class oracle_teacher {
 public:
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = true;

  explicit oracle_teacher(Score score, double tolerance = 0.0)
      : score_(std::move(score)), tolerance_(tolerance) {
    detail::require(tolerance >= 0 && std::isfinite(tolerance), "tolerance",
                    "must be finite and >= 0, got " + std::to_string(tolerance));
  }

  template <Segment S>
  double score(const S& s) const {
    return score_(s);
  }
  double tolerance() const noexcept { return tolerance_; }
  std::string name() const { return "oracle(" + score_.name() + ")"; }
  const Score& scorer() const noexcept { return score_; }

  /// The label the scores imply: the truth that noisy teachers are measured against.
  static plare::label compare(double first_score, double second_score, double tolerance) noexcept {
    const double d = second_score - first_score;
    if (std::abs(d) <= tolerance) return plare::label::equal();
    return d > 0 ? plare::label::second() : plare::label::first();
  }

  template <Segment S>
  teacher_result label(const S& a, const S& b, rng&) const {
    return teacher_result::success(compare(score(a), score(b), tolerance_));
  }

 private:
  Score score_;
  double tolerance_;
};

PLARE_END_NAMESPACE

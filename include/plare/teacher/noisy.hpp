// SPDX-License-Identifier: MIT
/// @file teacher/noisy.hpp
/// @brief A synthetic teacher that errs the way VLMs do, wrapped around any `ScoredTeacher`,
///        and the calibration that sets it to a measured VLM's accuracy and equal-label rate.
///
/// Error model, applied to the score difference d = score(second) - score(first):
/// 1. |d| < equal_threshold: "equal" (a VLM sees no difference between similar clips); else
///    "equal" with probability `equal_probability` whatever the gap (a VLM's "no difference" is
///    often about the clips' look, not their progress: the equal-label models of
///    `equal_label_model`);
/// 2. else, with probability |position_bias|: the favoured position (first if the bias is
///    negative, second if positive), whatever the clips show;
/// 3. else a Bradley-Terry choice: second with probability sigmoid(d / temperature)
///    (temperature 0: always the better one);
/// 4. then a plain flip with probability `flip`.
/// Accuracy is measured as a VLM's is: over the teacher's non-equal labels, against the true
/// preference (pairs whose true scores tie are left out).
/// The PLARE paper's measured Gemini rates (accuracy / equal labels): drawer-open 70.02 / 3.03 %,
/// sweep-into 69.42 / 11.41 %, plate-slide 80.67 / 35.53 %, door-open 70.01 / 10.32 %.
#pragma once

#include <algorithm>
#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "plare/concepts/teacher.hpp"
#include "plare/core/error.hpp"
#include "plare/core/segment.hpp"

PLARE_BEGIN_NAMESPACE

/// Parameters of the noisy teacher's error model (score units for temperature and threshold).
struct noise_model {
  double temperature = 0.0;
  double equal_threshold = 0.0;
  double flip = 0.0;
  double position_bias = 0.0;
  double equal_probability = 0.0;  ///< equal at random, independent of the gap

  void validate() const {
    detail::require(equal_probability >= 0 && equal_probability < 1, "equal_probability",
                    "must be a probability in [0, 1), got " + std::to_string(equal_probability));
    detail::require(std::isfinite(temperature) && temperature >= 0, "temperature",
                    "must be finite and >= 0, got " + std::to_string(temperature));
    detail::require(std::isfinite(equal_threshold) && equal_threshold >= 0, "equal_threshold",
                    "must be finite and >= 0, got " + std::to_string(equal_threshold));
    detail::require(flip >= 0 && flip <= 1, "flip",
                    "must be a probability in [0, 1], got " + std::to_string(flip));
    detail::require(position_bias >= -1 && position_bias <= 1, "position_bias",
                    "must be in [-1, 1], got " + std::to_string(position_bias));
  }

  /// The label for score difference `d`. Draws exactly four uniforms from `g` whatever the
  /// branch, so changing one parameter does not shift the random numbers of later pairs (the
  /// fourth, for random equal labels, comes last: the first three are what they always were).
  label apply(double d, rng& g) const {
    const double u_bias = uniform01(g), u_choice = uniform01(g), u_flip = uniform01(g),
                 u_equal = uniform01(g);
    if (std::abs(d) < equal_threshold || u_equal < equal_probability) return label::equal();
    bool second;
    if (u_bias < std::abs(position_bias)) {
      second = position_bias > 0;
    } else if (temperature == 0.0) {
      second = d > 0 || (d == 0 && u_choice < 0.5);
    } else {
      second = u_choice < 1.0 / (1.0 + std::exp(-d / temperature));
    }
    if (u_flip < flip) second = !second;
    return second ? label::second() : label::first();
  }

  std::string describe() const {
    return "T=" + std::to_string(temperature) + ",eq=" + std::to_string(equal_threshold) +
           ",flip=" + std::to_string(flip) + ",bias=" + std::to_string(position_bias) +
           (equal_probability > 0 ? ",peq=" + std::to_string(equal_probability) : std::string());
  }
};

/// Wraps a `ScoredTeacher` with a `noise_model`. Thread-safe when the inner teacher is.
template <class Inner>
class noisy_teacher {
 public:
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = is_thread_safe_teacher<Inner>;

  noisy_teacher(Inner inner, noise_model model) : inner_(std::move(inner)), model_(model) {
    model_.validate();
  }

  const Inner& inner() const noexcept { return inner_; }
  const noise_model& model() const noexcept { return model_; }
  std::string name() const { return "noisy(" + inner_.name() + ";" + model_.describe() + ")"; }

  template <Segment S>
  teacher_result label(const S& a, const S& b, rng& g) const {
    return teacher_result::success(model_.apply(inner_.score(b) - inner_.score(a), g));
  }

 private:
  Inner inner_;
  noise_model model_;
};

/// How a set of labels compares with the truth.
struct agreement {
  index labels = 0;    ///< labels compared
  index equal = 0;     ///< of which the teacher said equal
  index compared = 0;  ///< non-equal labels whose truth is not a tie
  index correct = 0;   ///< of those, agreeing with the truth
  double equal_rate() const noexcept {
    return labels ? static_cast<double>(equal) / static_cast<double>(labels) : 0.0;
  }
  double accuracy() const noexcept {
    return compared ? static_cast<double>(correct) / static_cast<double>(compared) : 0.0;
  }
  void add(label given, label truth) noexcept {
    ++labels;
    if (given.is_equal()) {
      ++equal;
      return;
    }
    if (truth.is_equal()) return;
    ++compared;
    correct += given == truth;
  }
};

namespace detail {
/// Expected accuracy of `m` over score differences `d` (truth = sign of d; ties left out).
inline double expected_accuracy(std::span<const double> d, const noise_model& m) {
  double sum = 0;
  index n = 0;
  const double b = std::abs(m.position_bias);
  for (double x : d) {
    if (std::abs(x) < m.equal_threshold || x == 0.0) continue;
    const double q =
        m.temperature == 0.0 ? 1.0 : 1.0 / (1.0 + std::exp(-std::abs(x) / m.temperature));
    const double bt = (1 - m.flip) * q + m.flip * (1 - q);
    const bool truth_second = x > 0;
    const bool favoured_second = m.position_bias > 0;
    const double forced = (truth_second == favoured_second) ? (1 - m.flip) : m.flip;
    sum += b * forced + (1 - b) * bt;
    ++n;
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}
}  // namespace detail

/// The gap-threshold and temperature part of `calibrate_noise`.
namespace detail {
inline noise_model calibrate_gap_noise(std::span<const double> differences, double target_accuracy,
                                       double target_equal_rate, double requested_equal_rate,
                                       double flip, double position_bias) {
  detail::require(!differences.empty(), "pairs", "calibration needs at least one pair");
  detail::require(requested_equal_rate >= 0 && requested_equal_rate < 1, "equal_rate",
                  "must be in [0, 1), got " + std::to_string(requested_equal_rate));
  detail::require(target_accuracy > 0 && target_accuracy <= 1, "accuracy",
                  "must be in (0, 1], got " + std::to_string(target_accuracy));
  noise_model m;
  m.flip = flip;
  m.position_bias = position_bias;
  m.validate();
  std::vector<double> mag(differences.size());
  std::transform(differences.begin(), differences.end(), mag.begin(),
                 [](double x) { return std::abs(x); });
  std::sort(mag.begin(), mag.end());
  const auto k =
      static_cast<std::size_t>(std::llround(target_equal_rate * static_cast<double>(mag.size())));
  if (k == 0) {
    m.equal_threshold = 0.0;
  } else {
    // halfway between the k-th smallest |d| and the next: exactly k pairs fall under it
    const double lo = mag[k - 1], hi = k < mag.size() ? mag[k] : mag[k - 1] * 2 + 1;
    if (hi <= lo)
      throw usage_error("equal_rate", "cannot be hit exactly: " + std::to_string(k) +
                                          " pairs share the score difference " +
                                          std::to_string(lo));
    m.equal_threshold = 0.5 * (lo + hi);
  }
  const double best = [&] {
    auto t = m;
    t.temperature = 0;
    return detail::expected_accuracy(differences, t);
  }();
  double scale = 0;
  for (double x : mag) scale = std::max(scale, x);
  if (scale == 0) scale = 1;
  const double worst = [&] {
    auto t = m;
    t.temperature = scale * 1e12;
    return detail::expected_accuracy(differences, t);
  }();
  if (target_accuracy > best + 1e-12 || target_accuracy < worst - 1e-12)
    throw usage_error("accuracy", std::to_string(target_accuracy) +
                                      " is outside the reachable range [" + std::to_string(worst) +
                                      ", " + std::to_string(best) +
                                      "] for this flip and position bias");
  double lo = std::log(scale * 1e-12), hi = std::log(scale * 1e12);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    m.temperature = std::exp(mid);
    if (detail::expected_accuracy(differences, m) > target_accuracy)
      lo = mid;
    else
      hi = mid;
  }
  m.temperature = std::exp(0.5 * (lo + hi));
  if (target_accuracy >= best - 1e-12) m.temperature = 0;
  return m;
}
}  // namespace detail

/// Where a noisy teacher's equal labels come from.
/// - `gap`: exactly the pairs with the smallest true gap |d| (a threshold), so ignoring them
///   can only remove near-ties;
/// - `random`: any pair, with one probability, independent of the gap: ignoring them removes
///   informative pairs too, as a VLM's "no difference" between clips that look alike does;
/// - `mix`: `gap_share` of the equal labels from the gap, the rest at random.
enum class equal_label_model { gap, random, mix };

inline const char* to_string(equal_label_model m) noexcept {
  return m == equal_label_model::gap ? "gap" : m == equal_label_model::random ? "random" : "mix";
}
/// @throws usage_error naming `option` for an unknown name.
inline equal_label_model parse_equal_label_model(const std::string& s,
                                                 const std::string& option = "equal_model") {
  if (s == "gap") return equal_label_model::gap;
  if (s == "random") return equal_label_model::random;
  if (s == "mix") return equal_label_model::mix;
  throw usage_error(option, "'" + s + "' is not an equal-label model (gap, random, mix)");
}

/// Finds the equal threshold, equal probability and temperature at which a noisy teacher with
/// the given `flip` and `position_bias` reaches `target_accuracy` and `target_equal_rate` in
/// expectation on pairs whose true score differences are `differences`, with its equal labels
/// from `equal_model` (`gap_share`: the share of the gap's in `mix`). Deterministic (no sampling).
/// @throws usage_error naming `accuracy` or `equal_rate` when the target cannot be reached.
inline noise_model calibrate_noise(std::span<const double> differences, double target_accuracy,
                                   double target_equal_rate, double flip = 0.0,
                                   double position_bias = 0.0,
                                   equal_label_model equal_model = equal_label_model::gap,
                                   double gap_share = 0.5) {
  detail::require(gap_share >= 0 && gap_share <= 1, "gap_share",
                  "must be in [0, 1], got " + std::to_string(gap_share));
  // random equal labels do not depend on the gap, so they leave the accuracy over the other
  // labels unchanged: calibrate the gap part and the temperature, then add them
  const double share = equal_model == equal_label_model::gap      ? 1.0
                       : equal_model == equal_label_model::random ? 0.0
                                                                  : gap_share;
  const double gap_rate = share * target_equal_rate;
  noise_model m = detail::calibrate_gap_noise(differences, target_accuracy, gap_rate,
                                              target_equal_rate, flip, position_bias);
  if (share < 1 && target_equal_rate > 0) {
    // the gap takes round(gap_rate * n) of n pairs exactly; the random part the rest, in
    // expectation
    const double n = static_cast<double>(differences.size());
    const double taken = std::round(gap_rate * n) / n;
    m.equal_probability = std::clamp((target_equal_rate - taken) / (1.0 - taken), 0.0, 1.0 - 1e-12);
  }
  return m;
}

/// The true score differences score(second) - score(first) of `pairs` under `teacher`.
template <class Teacher, Real Scalar>
std::vector<double> score_differences(const Teacher& teacher, const trajectory_dataset<Scalar>& ds,
                                      std::span<const pair_ref> pairs) {
  std::vector<double> d;
  d.reserve(pairs.size());
  for (const auto& p : pairs)
    d.push_back(teacher.score(segment_view<Scalar>(ds, p.second)) -
                teacher.score(segment_view<Scalar>(ds, p.first)));
  return d;
}

PLARE_END_NAMESPACE

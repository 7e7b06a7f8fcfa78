// SPDX-License-Identifier: MIT
/// @file train/callbacks.hpp
/// @brief Ready-made trainer callbacks: logging, evaluation every K steps, early stopping.
///        Any object with some of the hooks of `trainer::run` is a callback; these are examples
///        that cover the common cases.
#pragma once

#include <limits>
#include <string_view>
#include <utility>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE

/// Calls `f(stats)` after every `every`-th update (steps every-1, 2*every-1, ...) and after
/// the last one.
template <class F>
struct log_every {
  log_every(index every_, F f_) : every(every_), f(std::move(f_)) {
    detail::require(every > 0, "log_every", "must be positive");
  }
  index every;
  F f;
  template <class T>
  void on_step(T& t, const step_stats& st) {
    if ((st.step + 1) % every == 0 || t.done()) f(st);
  }
};

/// Averages the step statistics over windows of `every` updates and calls `f(mean, count)` at
/// the end of each window: after steps every-1, 2*every-1, ..., at the last step of the BC
/// phase (so no window mixes the phases: the BC window's scores are what CPL starts from) and
/// after the last update of a run. `mean.step`, `mean.bc_phase` and `mean.alpha` are the
/// window's last step's; every other field is the mean over the window (`score_std` the mean
/// within-batch spread). Sums of a few doubles: no allocation.
template <class F>
struct log_window_every {
  log_window_every(index every_, F f_) : every(every_), f(std::move(f_)) {
    detail::require(every > 0, "log_every", "must be positive");
  }
  index every;
  F f;
  step_stats sum{};
  index count = 0;
  step_stats last_{};
  /// The fields a window averages (the others are its last step's); `sum` holds their sums.
  static constexpr double step_stats::*averaged[] = {
      &step_stats::loss,        &step_stats::cpl_loss,
      &step_stats::bc_loss,     &step_stats::accuracy,
      &step_stats::lr,          &step_stats::score_mean,
      &step_stats::score_std,   &step_stats::logit_mean,
      &step_stats::saturated,   &step_stats::grad_norm,
      &step_stats::reward_loss, &step_stats::value_loss,
      &step_stats::q_loss,      &step_stats::advantage_mean,
      &step_stats::weight_mean};

  template <class T>
  void on_step(T& t, const step_stats& st) {
    add(st);
    const bool phase_ends = !t.done() && t.schedule().phase(st.step + 1) != st.phase;
    if ((st.step + 1) % every == 0 || phase_ends || t.done()) flush(st);
  }
  template <class T>
  void on_end(T&) {
    if (count > 0) flush(last_);  // a run stopped by another callback: its partial window
  }

 private:
  void add(const step_stats& s) {
    for (const auto field : averaged) sum.*field += s.*field;
    ++count;
    last_ = s;
  }
  void flush(const step_stats& last) {
    const double n = static_cast<double>(count);
    step_stats m = sum;
    m.step = last.step;
    m.bc_phase = last.bc_phase;
    m.alpha = last.alpha;
    m.phase = last.phase;
    for (const auto field : averaged) m.*field /= n;
    f(m, count);
    sum = {};
    last_ = {};
    count = 0;
  }
};

/// Calls `metric(trainer) -> double` after every `every`-th update (and, with `at_start`, once
/// before the first, as CPL's state configs evaluate at step 0) and records the curve.
template <class F>
struct evaluate_every {
  evaluate_every(index every_, F metric_, bool at_start_ = false)
      : every(every_), metric(std::move(metric_)), at_start(at_start_) {
    detail::require(every > 0, "eval_every", "must be positive");
  }
  index every;
  F metric;
  bool at_start;
  std::vector<std::pair<index, double>> history;  ///< (updates done, metric)

  template <class T>
  void on_begin(T& t) {
    if (at_start && t.step() == 0) history.emplace_back(0, metric(t));
  }
  template <class T>
  void on_step(T& t, const step_stats& st) {
    if ((st.step + 1) % every == 0) history.emplace_back(st.step + 1, metric(t));
  }
};

/// Stops training when `metric(trainer)`, evaluated every `every` updates, has not improved by
/// more than `min_delta` for `patience` evaluations (higher is better unless `minimise`).
template <class F>
struct early_stop {
  early_stop(index every_, index patience_, F metric_, double min_delta_ = 0.0,
             bool minimise_ = false)
      : every(every_),
        patience(patience_),
        metric(std::move(metric_)),
        min_delta(min_delta_),
        minimise(minimise_) {
    detail::require(every > 0, "early_stop", "the evaluation interval must be positive");
    detail::require(patience > 0, "patience", "must be positive");
  }
  index every;
  index patience;
  F metric;
  double min_delta;
  bool minimise;
  double best = -std::numeric_limits<double>::infinity();
  index since_best = 0;
  bool stop = false;

  template <class T>
  void on_step(T& t, const step_stats& st) {
    if ((st.step + 1) % every != 0) return;
    const double v = minimise ? -metric(t) : metric(t);
    if (v > best + min_delta) {
      best = v;
      since_best = 0;
    } else if (++since_best >= patience) {
      stop = true;
    }
  }
  bool should_stop() const noexcept { return stop; }
};

PLARE_END_NAMESPACE

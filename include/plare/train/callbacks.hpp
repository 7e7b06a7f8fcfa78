// SPDX-License-Identifier: MIT
/// @file train/callbacks.hpp
/// @brief Ready-made trainer callbacks: logging, evaluation every K steps, early stopping.
///        Any object with some of the hooks of `trainer::run` is a callback; these are examples
///        that cover the common cases.
#pragma once

#include <limits>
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
  early_stop(index every_, index patience_, F metric_, double min_delta_ = 0.0, bool minimise_ = false)
      : every(every_), patience(patience_), metric(std::move(metric_)), min_delta(min_delta_), minimise(minimise_) {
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

// SPDX-License-Identifier: MIT
/// @file train/guard.hpp
/// @brief Trainer callbacks that end a run cleanly: at the first non-finite loss or weight
///        (`stop_on_non_finite`), and on SIGINT/SIGTERM (`stop_on_signal`).
///
/// Pass `stop_on_non_finite` *before* `checkpoint_every` in `trainer::run(...)`: callbacks run in
/// order, so a diverged step throws before it could be saved, and the last checkpoint on disk is
/// the last good one. A non-finite gradient shows as non-finite weights after Adam's update, so
/// checking the weights (one pass over P numbers, small beside a training step) covers it.
#pragma once

#include <csignal>
#include <cmath>
#include <cstdio>
#include <string>

#include "plare/core/error.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE

/// A training run that produced a NaN or infinity. `step()` is the update that did.
class training_diverged : public error {
 public:
  training_diverged(index step, const std::string& what) : error(what), step_(step) {}
  index step() const noexcept { return step_; }

 private:
  index step_;
};

/// Throws `training_diverged` at the first update whose loss or resulting weights are not
/// finite, naming the step, the phase and the batch (its position in the sampler's epoch).
template <Real S>
struct stop_on_non_finite {
  template <class T>
  void on_step(T& t, const step_stats& st) {
    const bool loss_ok = std::isfinite(st.loss) && std::isfinite(st.cpl_loss) &&
                         std::isfinite(st.bc_loss) && std::isfinite(st.value_loss) &&
                         std::isfinite(st.q_loss);
    const auto& p = t.policy().parameters();
    std::size_t bad = p.size();
    if (loss_ok) {
      for (std::size_t i = 0; i < p.size(); ++i)
        if (!std::isfinite(p[i])) [[unlikely]] {
          bad = i;
          break;
        }
      if (bad == p.size()) return;
    }
    const trainer_state s = t.state();
    // IQL's updates draw transitions from their own sampler (trainer_state's extra_*)
    const bool transitions = t.config().algo == algorithm::iql ||
                             (t.config().algo == algorithm::rlvlmf && st.phase != 0);
    const index B = transitions ? t.config().iql_batch : t.config().batch;
    const index cursor = transitions ? s.extra_cursor : s.sampler_cursor;
    const std::int64_t epoch = transitions ? s.extra_epoch : s.sampler_epoch;
    const std::string batch =
        std::string(transitions ? "batch of transitions " : "batch of pairs ") +
        std::to_string(cursor - B) + ".." + std::to_string(cursor - 1) + " of epoch " +
        std::to_string(epoch);
    const std::string what = loss_ok ? "weight " + std::to_string(bad) + " became " +
                                           std::to_string(p[bad]) + " (a non-finite gradient)"
                                     : "the loss is " + std::to_string(st.loss) + " (cpl " +
                                           std::to_string(st.cpl_loss) + ", bc " +
                                           std::to_string(st.bc_loss) + ")";
    char lr[32];
    std::snprintf(lr, sizeof lr, "%g", st.lr);
    throw training_diverged(
        st.step, "training diverged at step " + std::to_string(st.step) + " (" +
                     t.algorithm().phase_name(st.phase) + " phase, lr " + lr + ", " + batch +
                     "): " + what +
                     "; stopped before saving it, the last checkpoint is the last good state "
                     "(try a lower --lr)");
  }
};

namespace detail {
inline volatile std::sig_atomic_t& stop_signal() {
  static volatile std::sig_atomic_t s = 0;
  return s;
}
extern "C" inline void plare_on_stop_signal(int sig) {
  stop_signal() = sig;
  std::signal(sig, SIG_DFL);  // a second signal ends the process at once
}
}  // namespace detail

/// Stops `trainer::run` after the current update on SIGINT or SIGTERM (the run's `on_end`
/// callbacks then run, so `checkpoint_every` writes a checkpoint). Installs the handlers while
/// alive; `signal()` is the one received, 0 if none.
struct stop_on_signal {
  stop_on_signal() {
    detail::stop_signal() = 0;
    old_int_ = std::signal(SIGINT, detail::plare_on_stop_signal);
    old_term_ = std::signal(SIGTERM, detail::plare_on_stop_signal);
  }
  ~stop_on_signal() {
    std::signal(SIGINT, old_int_ == SIG_ERR ? SIG_DFL : old_int_);
    std::signal(SIGTERM, old_term_ == SIG_ERR ? SIG_DFL : old_term_);
  }
  stop_on_signal(const stop_on_signal&) = delete;
  stop_on_signal& operator=(const stop_on_signal&) = delete;
  bool should_stop() const noexcept { return detail::stop_signal() != 0; }
  int signal() const noexcept { return static_cast<int>(detail::stop_signal()); }

 private:
  using handler = void (*)(int);
  handler old_int_ = SIG_DFL, old_term_ = SIG_DFL;
};

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file train/algorithms.hpp
/// @brief The `Algorithm` models on labelled segment pairs: `bc_algorithm` (behaviour cloning),
///        `cpl_algorithm` (CPL: a BC phase 0, then the preference loss in phase 1) and
///        `configured_algorithm` (one of the two, chosen by `train_config::algo` at run time).
///
/// All of them draw batches of pairs with the same epoch sampler, compute the policy's per-step
/// log-likelihoods (CPL's surrogate -||mu(s) - a||^2) and log CPL's batch statistics in every
/// phase, so a BC run and a CPL run report the same columns.
///
/// Data-scaled temperature (`cpl_algorithm_options::alpha_target > 0`, issue 25): when the BC
/// phase ends (after the last phase-0 update, or before the first update without a phase 0)
/// alpha is set so that the median |sum_t gamma^t log pi| over the training pairs' segments,
/// times alpha, equals `alpha_target`. The policy is measured as the loss sees it: training mode,
/// dropout masks from their own stream (stream 2 of the seed; the training's dropout stream is
/// untouched).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "plare/concepts/algorithm.hpp"
#include "plare/concepts/loss.hpp"
#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/filter/label_filters.hpp"
#include "plare/loss/bc.hpp"
#include "plare/loss/cpl.hpp"
#include "plare/loss/likelihood.hpp"
#include "plare/train/batch.hpp"
#include "plare/train/step.hpp"

PLARE_BEGIN_NAMESPACE

/// How alpha was chosen (`alpha_target > 0`).
struct alpha_choice {
  bool chosen = false;
  double alpha = 0;           ///< the alpha in use
  double median_abs_sum = 0;  ///< median |sum_t gamma^t log pi| over the segments (alpha = 1)
  index segments = 0;         ///< segments measured (0: restored from a checkpoint)
  index at_step = 0;          ///< updates done when it was chosen
};

/// What the pair algorithms share: the batch, the sampler and the seed of the run.
struct pair_algorithm_options {
  index batch = 96;              ///< pairs per batch
  std::uint64_t seed = 0;        ///< the run's seed (the sampler's stream is derived from it)
  cpl_options stats{};           ///< the alpha, bias and discount of the logged CPL statistics
  bc_data bc_on = bc_data::all;  ///< BC on all segments or on the preferred ones
};

namespace detail {

/// The machinery of one update on a batch of pairs. The pairs live behind a `unique_ptr`, so the
/// batch gatherer's pointer to them survives moving the algorithm into its trainer.
template <Real S>
class pair_update {
 public:
  pair_update(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
              const pair_algorithm_options& o)
      : pairs_(std::make_unique<std::vector<training_pair>>(std::move(pairs))),
        batch_(ds, *pairs_, o.batch),
        sampler_(static_cast<index>(pairs_->size()), o.batch, o.seed ^ 0x5A3B1E5D0C9F7A21ull),
        stats_(o.stats),
        bc_(o.bc_on) {
    const index n = 2 * batch_.batch_size() * batch_.segment_length();
    logp_.resize(batch_.segment_length(), 2 * batch_.batch_size());
    d_logp_.resize(logp_.rows(), logp_.cols());
    d_bc_.resize(logp_.rows(), logp_.cols());
    d_mu_.resize(ds.action_dim(), n);
  }

  index segment_length() const noexcept { return batch_.segment_length(); }
  index pair_count() const noexcept { return batch_.pair_count(); }
  index batch_size() const noexcept { return batch_.batch_size(); }

  /// Gathers the next batch, runs the training forward pass and fills `logp_`, `d_bc_` and the
  /// statistics of `st` (BC loss, CPL's accuracy and score regime).
  template <class P>
  void forward(P& policy, rng& dropout, step_stats& st) {
    batch_.gather(sampler_.next());
    const matrix<S>& mu = policy.forward_train(batch_.obs, dropout);
    squared_error_log_likelihood<S>(mu, batch_.act, diff_, logp_);
    st.bc_loss = bc_.value_and_gradient(logp_, y(), d_bc_);
    const cpl_batch_stats bs = stats_.batch_stats(logp_, y(), w());
    st.accuracy = bs.accuracy;
    st.score_mean = bs.score_mean;
    st.score_std = bs.score_std;
    st.logit_mean = bs.logit_mean;
    st.saturated = bs.saturated;
  }

  /// Back-propagates `d_logp_` into the policy's gradient and steps the optimizer.
  template <class P, class O>
  void backward_and_step(P& policy, O& opt, step_stats& st) {
    squared_error_backward<S>(diff_, d_logp_, d_mu_);
    const auto params = policy.parameters();
    if (grad_.size() != params.size()) grad_.resize(params.size());  // the first update only
    policy.backward(d_mu_, grad_);
    double g2 = 0;
    for (const S g : grad_) g2 += static_cast<double>(g) * static_cast<double>(g);
    st.grad_norm = std::sqrt(g2);
    opt.step(params, std::span<const S>(grad_));
  }

  std::span<const S> y() const noexcept { return batch_.y; }
  std::span<const S> w() const noexcept { return batch_.w; }

  void save(trainer_state& s) const noexcept {
    s.sampler_epoch = sampler_.epoch();
    s.sampler_cursor = sampler_.cursor();
    s.alpha = stats_.options().alpha;
  }
  void restore(const trainer_state& s) { sampler_.restore(s.sampler_epoch, s.sampler_cursor); }

  /// The logged statistics use `a` from now on.
  void set_stats_alpha(double a) {
    cpl_options o = stats_.options();
    o.alpha = a;
    stats_ = cpl_loss(o);
  }
  const cpl_options& stats_options() const noexcept { return stats_.options(); }

  /// Median |sum_t gamma^t log pi| over all training segments, measured in batches of the training
  /// shape (no buffer changes size), in training mode with dropout masks from `g`.
  template <class P>
  double median_abs_segment_sum(P& policy, rng& g, double discount, index& segments) {
    const index b = batch_.batch_size(), n = batch_.pair_count(), l = batch_.segment_length();
    std::vector<index> idx(static_cast<std::size_t>(b));
    std::vector<double> sums;
    sums.reserve(static_cast<std::size_t>(2 * n));
    for (index first = 0; first < n; first += b) {
      const index real = std::min(b, n - first);
      for (index k = 0; k < b; ++k)
        idx[static_cast<std::size_t>(k)] = (first + k) % n;  // the tail wraps round
      batch_.gather(idx);
      const matrix<S>& mu = policy.forward_train(batch_.obs, g);
      squared_error_log_likelihood<S>(mu, batch_.act, diff_, logp_);
      for (const index k0 : {index{0}, b})
        for (index k = k0; k < k0 + real; ++k) {
          double s = 0, d = 1;
          for (index t = 0; t < l; ++t) {
            s += d * static_cast<double>(logp_(t, k));
            d *= discount;
          }
          sums.push_back(std::abs(s));
        }
    }
    const std::size_t m = sums.size() / 2;
    std::nth_element(sums.begin(), sums.begin() + static_cast<std::ptrdiff_t>(m), sums.end());
    double median = sums[m];
    if (sums.size() % 2 == 0)
      median = 0.5 * (median + *std::max_element(sums.begin(),
                                                 sums.begin() + static_cast<std::ptrdiff_t>(m)));
    segments = static_cast<index>(sums.size());
    return median;
  }

  matrix<S> logp_, d_logp_, d_bc_;

 private:
  std::unique_ptr<std::vector<training_pair>> pairs_;
  pair_batch<S> batch_;
  epoch_sampler sampler_;
  cpl_loss stats_;  ///< CPL's logged accuracy and score regime
  bc_loss bc_;
  matrix<S> diff_, d_mu_;
  std::vector<S> grad_;
};

}  // namespace detail

/// Behaviour cloning on the pairs' segments (all of them, or the preferred ones): one phase.
template <Real S>
class bc_algorithm {
 public:
  using algorithm_concept = algorithm_tag;
  using scalar_type = S;

  bc_algorithm(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
               const pair_algorithm_options& o)
      : u_(ds, std::move(pairs), o) {}

  template <class P, class O>
  step_stats update(P& policy, O& opt, const step_context& c) {
    return bc_step(policy, opt, c, nullptr);
  }

  void save_state(trainer_state& s) const noexcept { u_.save(s); }
  template <class P>
  void restore_state(const trainer_state& s, P&, const step_context&) {
    u_.restore(s);
  }
  const char* phase_name(index) const noexcept { return "bc"; }

  index segment_length() const noexcept { return u_.segment_length(); }
  index pair_count() const noexcept { return u_.pair_count(); }
  alpha_choice alpha_state() const noexcept { return {false, u_.stats_options().alpha, 0, 0, 0}; }

 protected:
  /// One BC update; `on` replaces the BC loss of all segments (SFT's preferred-only phase).
  template <class P, class O>
  step_stats bc_step(P& policy, O& opt, const step_context& c, const bc_loss* on) {
    step_stats st;
    st.step = c.step;
    st.bc_phase = true;
    st.alpha = u_.stats_options().alpha;
    st.lr = c.lr;
    u_.forward(policy, *c.dropout, st);
    if (on) st.bc_loss = on->value_and_gradient(u_.logp_, u_.y(), u_.d_bc_);
    st.loss = st.bc_loss;
    u_.d_logp_ = u_.d_bc_;
    u_.backward_and_step(policy, opt, st);
    return st;
  }

  detail::pair_update<S> u_;
};

/// CPL's SFT baseline: phase 0 is BC on all segments of the pairs, phase 1 BC on the preferred
/// segment of each pair only (the trainer's two-phase schedule switches at `bc_steps`).
template <Real S>
class sft_algorithm : public bc_algorithm<S> {
 public:
  sft_algorithm(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
                pair_algorithm_options o)
      : bc_algorithm<S>(ds, std::move(pairs), (o.bc_on = bc_data::all, o)),
        preferred_(bc_data::preferred) {}

  template <class P, class O>
  step_stats update(P& policy, O& opt, const step_context& c) {
    return this->bc_step(policy, opt, c, c.phase != 0 ? &preferred_ : nullptr);
  }
  const char* phase_name(index phase) const noexcept { return phase == 0 ? "bc" : "sft"; }

 private:
  bc_loss preferred_;
};

/// CPL's options beside the shared ones.
struct cpl_algorithm_options {
  double bc_coeff = 0;      ///< CPL-BC: weight of the BC term in phase 1
  double alpha_target = 0;  ///< > 0: choose alpha when phase 0 ends (see the file comment)
};

/// CPL (algorithm.md A.5): phase 0 is BC; phase 1 optimises `Loss` (a `PreferenceLoss`), plus
/// `bc_coeff` x BC. The phases come from the trainer's schedule (`two_phase_schedule` is CPL's).
template <Real S, class Loss>  // Loss = cpl_loss (plare/fwd.hpp)
class cpl_algorithm {
  static_assert(check_preference_loss<Loss, S>());

 public:
  using algorithm_concept = algorithm_tag;
  using scalar_type = S;
  using loss_type = Loss;

  cpl_algorithm(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
                const pair_algorithm_options& o, Loss loss, cpl_algorithm_options c = {})
      : u_(ds, std::move(pairs), o), loss_(std::move(loss)), c_(c), seed_(o.seed) {
    alpha_.alpha = o.stats.alpha;
  }
  /// CPL's loss with the statistics' options.
  cpl_algorithm(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
                const pair_algorithm_options& o,
                cpl_algorithm_options c = {}) requires std::same_as<Loss, cpl_loss>
      : cpl_algorithm(ds, std::move(pairs), o, cpl_loss(o.stats), c) {}

  template <class P, class O>
  step_stats update(P& policy, O& opt, const step_context& c) {
    if (alpha_pending(c.phase))
      choose_alpha(policy, c.step);  // no BC phase: before the first update
    step_stats st;
    st.step = c.step;
    st.bc_phase = c.phase == 0;
    st.alpha = u_.stats_options().alpha;
    st.lr = c.lr;
    u_.forward(policy, *c.dropout, st);
    if (st.bc_phase) {
      st.loss = st.bc_loss;
      u_.d_logp_ = u_.d_bc_;
    } else {
      st.cpl_loss = loss_.value_and_gradient(u_.logp_, u_.y(), u_.w(), u_.d_logp_);
      st.loss = st.cpl_loss;
      if (c_.bc_coeff > 0) {
        st.loss += c_.bc_coeff * st.bc_loss;
        u_.d_logp_ += static_cast<S>(c_.bc_coeff) * u_.d_bc_;
      }
    }
    u_.backward_and_step(policy, opt, st);
    if (alpha_pending(c.next_phase))
      choose_alpha(policy, c.step + 1);  // the BC phase has just ended
    return st;
  }

  void save_state(trainer_state& s) const noexcept { u_.save(s); }
  /// With `alpha_target > 0` and the choice made before `s.step` (phase 1, past update 0), takes
  /// back the chosen alpha; a fixed alpha stays the configured one.
  template <class P>
  void restore_state(const trainer_state& s, P&, const step_context& at) {
    if (c_.alpha_target > 0 && at.phase == 1 && s.step > 0) {
      if (!(std::isfinite(s.alpha) && s.alpha > 0)) [[unlikely]]
        throw usage_error("alpha",
                          "the restored alpha must be positive, got " + std::to_string(s.alpha));
      set_alpha(s.alpha);
      alpha_ = {true, s.alpha, c_.alpha_target / s.alpha, 0, at.phase_begin};
    }
    u_.restore(s);
  }
  const char* phase_name(index phase) const noexcept { return phase == 0 ? "bc" : "cpl"; }

  const Loss& loss() const noexcept { return loss_; }
  index segment_length() const noexcept { return u_.segment_length(); }
  index pair_count() const noexcept { return u_.pair_count(); }
  /// The alpha in use and, with `alpha_target > 0`, how it was chosen.
  const alpha_choice& alpha_state() const noexcept { return alpha_; }

 private:
  bool alpha_pending(index phase) const noexcept {
    return !alpha_.chosen && c_.alpha_target > 0 && phase == 1;
  }

  /// The chosen alpha reaches both the optimised loss and the logged statistics.
  void set_alpha(double a) {
    u_.set_stats_alpha(a);
    if constexpr (std::is_same_v<Loss, cpl_loss>) {
      loss_ = cpl_loss(u_.stats_options());
    } else if constexpr (requires(Loss & l) { l.set_alpha(a); }) {
      loss_.set_alpha(a);
    } else {
      throw usage_error(
          "alpha",
          "auto needs CPL's loss (or a loss with set_alpha); this trainer's loss has no alpha");
    }
  }

  template <class P>
  void choose_alpha(P& policy, index at_step) {
    rng g = rng::stream(seed_, 2);
    index segments = 0;
    const double median =
        u_.median_abs_segment_sum(policy, g, u_.stats_options().discount, segments);
    if (!(std::isfinite(median) && median > 0)) [[unlikely]]
      throw usage_error("alpha",
                        "auto: the median |sum log pi| over the training segments is " +
                            std::to_string(median) +
                            " (the policy reproduces the data exactly?); use a fixed alpha");
    set_alpha(c_.alpha_target / median);
    alpha_ = {true, u_.stats_options().alpha, median, segments, at_step};
  }

  detail::pair_update<S> u_;
  Loss loss_;
  cpl_algorithm_options c_;
  std::uint64_t seed_;
  alpha_choice alpha_;
};

/// BC or CPL, as `algo` says at run time (the program's `--algo`): one trainer type for both.
/// The variant's dispatch is one branch per update.
template <Real S, class Loss>  // Loss = cpl_loss (plare/fwd.hpp)
class configured_algorithm {
 public:
  using algorithm_concept = algorithm_tag;
  using scalar_type = S;
  using loss_type = Loss;

  explicit configured_algorithm(bc_algorithm<S> a) : v_(std::move(a)) {}
  explicit configured_algorithm(cpl_algorithm<S, Loss> a) : v_(std::move(a)) {}
  explicit configured_algorithm(sft_algorithm<S> a) : v_(std::move(a)) {}

  template <class P, class O>
  step_stats update(P& policy, O& opt, const step_context& c) {
    return std::visit([&](auto& a) { return a.update(policy, opt, c); }, v_);
  }
  void save_state(trainer_state& s) const {
    std::visit([&](const auto& a) { a.save_state(s); }, v_);
  }
  template <class P>
  void restore_state(const trainer_state& s, P& p, const step_context& at) {
    std::visit([&](auto& a) { a.restore_state(s, p, at); }, v_);
  }
  const char* phase_name(index phase) const {
    return std::visit([&](const auto& a) { return a.phase_name(phase); }, v_);
  }
  index segment_length() const {
    return std::visit([](const auto& a) { return a.segment_length(); }, v_);
  }
  index pair_count() const {
    return std::visit([](const auto& a) { return a.pair_count(); }, v_);
  }
  alpha_choice alpha_state() const {
    return std::visit([](const auto& a) { return alpha_choice(a.alpha_state()); }, v_);
  }
  /// The preference loss (CPL) or null (BC).
  const Loss* loss() const noexcept {
    const auto* c = std::get_if<cpl_algorithm<S, Loss>>(&v_);
    return c ? &c->loss() : nullptr;
  }
  /// The algorithm held, or null: `target<bc_algorithm<float>>()`.
  template <class A>
  const A* target() const noexcept {
    return std::get_if<A>(&v_);
  }

 private:
  std::variant<bc_algorithm<S>, cpl_algorithm<S, Loss>, sft_algorithm<S>> v_;
};

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file train/trainer.hpp
/// @brief The CPL / BC trainer with CPL's two-phase schedule (algorithm.md A.5) and callbacks.
///
/// Schedule for `algo = cpl`, step s = 0, 1, ...:
/// - s < bc_steps: the BC loss only, at the constant base learning rate (CPL's dummy
///   LambdaLR(1.0)); the CPL loss is not used and logged as 0.
/// - after the update of step s = bc_steps - 1 the optimiser is recreated (moments and step
///   count reset) and the linear warm-up starts: the scheduler is created at k = 0 (lr 0) and
///   stepped once before the next update, so the update of step s >= bc_steps uses
///   lr = base * min(1, (s - bc_steps + 1) / warmup_steps): the first CPL update has base/10000.
/// - s >= bc_steps: loss = CPL + bc_coeff * BC.
/// Pitfall kept from CPL: with bc_steps = 0 the switch (s = bc_steps - 1 = -1) never happens,
/// so there is no warm-up and the learning rate stays at its base value throughout.
/// `algo = bc`: BC only, constant learning rate, for all steps.
/// CPL's loop runs steps 0..total_steps inclusive; here `steps` counts updates, so CPL's
/// total_steps = T is `steps = T + 1`.
///
/// Data-scaled temperature (`alpha_target > 0`, issue 25): when the BC phase ends (after the
/// update of step bc_steps - 1, or before step 0 without a BC phase) alpha is set so that the
/// median |sum_t gamma^t log pi| over the training pairs' segments, times alpha, equals
/// `alpha_target`. The policy is measured as the loss sees it: training mode, dropout masks
/// from their own stream (the training's dropout stream is untouched).
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/loss/bc.hpp"
#include "plare/loss/cpl.hpp"
#include "plare/loss/likelihood.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/concepts/loss.hpp"
#include "plare/concepts/optimizer.hpp"
#include "plare/optim/adam.hpp"
#include "plare/train/batch.hpp"

PLARE_BEGIN_NAMESPACE

enum class algorithm { cpl, bc };

inline const char* to_string(algorithm a) noexcept { return a == algorithm::cpl ? "cpl" : "bc"; }

/// PLARE's values (algorithm.md B.3: configs/plare.yaml and run_plare.sh) for the options a user
/// does not choose. CPL's loop runs total_steps + 1 updates; 500k updates here give the same 101
/// evaluation points (0, 5k, ..., 500k).
namespace paper {
inline constexpr index steps = 500000;
inline constexpr index bc_steps = 200000;
inline constexpr index warmup_steps = 10000;
inline constexpr index batch = 96;
inline constexpr index segment_length = 64;
inline constexpr double lr = 1e-4;
inline constexpr index eval_every = 5000;
inline constexpr index eval_episodes = 25;
inline constexpr index eval_episode_length = 250;

/// PLARE's per-task dropout (run_plare.sh): 0.4 on drawer-open and plate-slide, 0.25 on
/// sweep-into, door-open and any other task (train.py's default).
inline double dropout(std::string_view task) noexcept {
  return task == "drawer-open" || task == "plate-slide" ? 0.4 : 0.25;
}
}  // namespace paper

/// Everything that decides a training run (stored in every checkpoint). The defaults are
/// PLARE's (`paper::`), with dropout 0.25 when no task is known (`paper::dropout(task)` gives
/// the per-task value).
struct train_config {
  algorithm algo = algorithm::cpl;
  std::vector<index> hidden{512, 512};
  double dropout = 0.25;
  cpl_options cpl{};            ///< alpha, contrastive bias lambda, discount gamma
  double bc_coeff = 0.0;        ///< CPL-BC: weight of the BC term in the CPL phase
  bc_data bc_on = bc_data::all; ///< BC on all segments or on the preferred ones
  index bc_steps = paper::bc_steps;  ///< length of the BC phase
  index steps = paper::steps;        ///< number of updates
  index batch = paper::batch;        ///< pairs per batch
  double lr = paper::lr;
  double weight_decay = 0.0;
  index warmup_steps = paper::warmup_steps;  ///< linear warm-up after the BC phase (0: none)
  std::uint64_t seed = 0;
  /// 0: `cpl.alpha` is used as given (CPL). > 0: alpha is chosen at the end of the BC phase so
  /// the policy's median |A| over the training segments is this (see the file comment).
  double alpha_target = 0;

  /// Whether CPL's learning rate reaches its base value within `steps` (the warm-up ends with the
  /// update of step bc_steps + warmup_steps - 1). True when there is no warm-up at all.
  bool warmup_finishes() const noexcept {
    return algo != algorithm::cpl || bc_steps == 0 || warmup_steps == 0 || bc_steps + warmup_steps <= steps;
  }

  /// PLARE's proportions for a run of `total` updates: the BC phase 40% (200k of 500k), the
  /// warm-up 2% (10k of 500k), at least one step each.
  void scale_schedule(index total) noexcept {
    steps = total;
    bc_steps = std::max<index>(1, (total * paper::bc_steps + paper::steps / 2) / paper::steps);
    warmup_steps = std::max<index>(1, (total * paper::warmup_steps + paper::steps / 2) / paper::steps);
  }

  /// @throws usage_error naming the option.
  void validate() const {
    cpl.validate();
    mlp_config m;
    m.observation_dim = 1;
    m.action_dim = 1;
    m.hidden = hidden;
    m.dropout = dropout;
    m.validate();
    if (!(bc_coeff >= 0)) [[unlikely]]
      throw usage_error("bc_coeff", "must be >= 0, got " + std::to_string(bc_coeff));
    if (!(bc_steps >= 0)) [[unlikely]]
      throw usage_error("bc_steps", "must be >= 0, got " + std::to_string(bc_steps));
    if (!(steps >= 0)) [[unlikely]]
      throw usage_error("steps", "must be >= 0, got " + std::to_string(steps));
    if (!(batch > 0)) [[unlikely]]
      throw usage_error("batch", "must be positive, got " + std::to_string(batch));
    if (!(std::isfinite(lr) && lr > 0)) [[unlikely]]
      throw usage_error("lr", "must be positive, got " + std::to_string(lr));
    if (!(weight_decay >= 0)) [[unlikely]]
      throw usage_error("weight_decay", "must be >= 0");
    if (!(warmup_steps >= 0)) [[unlikely]]
      throw usage_error("warmup_steps", "must be >= 0");
    if (!(std::isfinite(alpha_target) && alpha_target >= 0)) [[unlikely]]
      throw usage_error("alpha_target", "must be positive and finite (or 0: fixed alpha), got " + std::to_string(alpha_target));
  }

  /// Refuses a CPL schedule whose warm-up cannot end within `steps` (`plare train` calls it: a
  /// run's `steps` is its length there). Not part of `validate()`, because a library user may
  /// run a trainer in pieces, setting `steps` to where a piece stops.
  /// @throws usage_error naming warmup_steps and the numbers.
  void validate_schedule() const {
    if (!warmup_finishes()) [[unlikely]]
      throw usage_error("warmup_steps",
                        std::to_string(warmup_steps) + " warm-up steps after " + std::to_string(bc_steps) +
                            " BC steps end at update " + std::to_string(bc_steps + warmup_steps) + ", but the run has " +
                            std::to_string(steps) + " updates, so the learning rate would never reach " +
                            std::to_string(lr) + "; give more steps, fewer BC or warm-up steps, or scale the "
                            "schedule to PLARE's proportions (40% BC, 2% warm-up)");
  }
};

/// What one update did.
struct step_stats {
  index step = 0;          ///< the step just run (0-based)
  bool bc_phase = false;   ///< BC-only update
  double loss = 0;         ///< the optimised loss
  double cpl_loss = 0;     ///< 0 in the BC phase (CPL logs it so)
  double bc_loss = 0;
  double accuracy = 0;     ///< preference accuracy of the batch, CPL's definition
  double lr = 0;           ///< learning rate of this update
  // the loss's regime on this batch (cpl_batch_stats; also computed in the BC phase)
  double score_mean = 0;   ///< mean segment score A = alpha sum_t gamma^t log pi
  double score_std = 0;    ///< spread of A over the batch's segments
  double logit_mean = 0;   ///< mean biased logit of the targets
  double saturated = 0;    ///< share of pairs with |logit| > cpl_saturation_logit
  double grad_norm = 0;    ///< Euclidean norm of the gradient of the optimised loss
  double alpha = 0;        ///< the alpha of this step's scores
};

/// How alpha was chosen (`train_config::alpha_target > 0`).
struct alpha_choice {
  bool chosen = false;
  double alpha = 0;            ///< the alpha in use
  double median_abs_sum = 0;   ///< median |sum_t gamma^t log pi| over the segments (alpha = 1)
  index segments = 0;          ///< segments measured (0: restored from a checkpoint)
  index at_step = 0;           ///< updates done when it was chosen
};

/// The mutable state beside weights and moments, for checkpoints.
struct trainer_state {
  index step = 0;                ///< next step to run
  rng::state_type dropout_rng{};
  std::int64_t sampler_epoch = 0;
  index sampler_cursor = 0;
  double alpha = 0;              ///< the alpha in use (chosen once with alpha_target > 0)
};

/// Trains an `mlp_policy<S>` on labelled pairs of a trajectory dataset. The dataset and the
/// pairs must outlive the trainer. Same seed, same data: the same weights bit for bit.
///
/// `Loss` (a `PreferenceLoss`) is the loss of the preference phase and `Optimizer` (an
/// `Optimizer`) makes the updates; the defaults are CPL's loss and Adam, built from the config
/// (`cfg.cpl`, `cfg.lr`, `cfg.weight_decay`). Any others, e.g. `any_preference_loss<S>` and
/// `any_optimizer<S>` from the registries, are passed to the constructor. The BC phase and the
/// logged accuracy stay CPL's (`bc_loss`, `cpl_loss::accuracy`).
template <Real S, class Loss = cpl_loss, class Optimizer = adam<S>>
class trainer {
  // a wrong type fails here, with one sentence, instead of deep inside train_step
  static_assert(check_preference_loss<Loss, S>());
  static_assert(check_optimizer<Optimizer, S>());

 public:
  using loss_type = Loss;
  using optimizer_type = Optimizer;

  /// CPL's loss and Adam from the configuration.
  /// @throws usage_error for a bad configuration, empty or inconsistent pairs, or a batch
  ///         larger than the number of pairs.
  trainer(train_config cfg, const trajectory_dataset<S>& ds, std::vector<training_pair> pairs)
    requires(std::same_as<Loss, cpl_loss> && std::same_as<Optimizer, adam<S>>)
      : cfg_((cfg.validate(), std::move(cfg))),
        pairs_(std::move(pairs)),
        batch_(ds, pairs_, cfg_.batch),
        sampler_(static_cast<index>(pairs_.size()), cfg_.batch, cfg_.seed ^ 0x5A3B1E5D0C9F7A21ull),
        policy_(make_policy(ds, cfg_)),
        opt_(adam_options{.learning_rate = cfg_.lr, .weight_decay = cfg_.weight_decay}),
        loss_(cfg_.cpl),
        cpl_(cfg_.cpl),
        bc_(cfg_.bc_on),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {
    allocate(ds);
  }

  /// A given preference loss and optimizer; the optimizer's learning rate is set from the
  /// schedule (`cfg.lr`, warm-up) before every update.
  trainer(train_config cfg, const trajectory_dataset<S>& ds, std::vector<training_pair> pairs, Loss loss,
          Optimizer optimizer)
      : cfg_((cfg.validate(), std::move(cfg))),
        pairs_(std::move(pairs)),
        batch_(ds, pairs_, cfg_.batch),
        sampler_(static_cast<index>(pairs_.size()), cfg_.batch, cfg_.seed ^ 0x5A3B1E5D0C9F7A21ull),
        policy_(make_policy(ds, cfg_)),
        opt_(std::move(optimizer)),
        loss_(std::move(loss)),
        cpl_(cfg_.cpl),
        bc_(cfg_.bc_on),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {
    allocate(ds);
  }

 private:
  void allocate(const trajectory_dataset<S>& ds) {
    alpha_.alpha = cfg_.cpl.alpha;
    const index n = 2 * batch_.batch_size() * batch_.segment_length();
    logp_.resize(batch_.segment_length(), 2 * batch_.batch_size());
    d_logp_.resize(logp_.rows(), logp_.cols());
    d_bc_.resize(logp_.rows(), logp_.cols());
    d_mu_.resize(ds.action_dim(), n);
    grad_.resize(static_cast<std::size_t>(policy_.parameter_count()));
  }

 public:
  // the batch gatherer and the policy keep pointers into the trainer's members
  trainer(const trainer&) = delete;
  trainer& operator=(const trainer&) = delete;

  const train_config& config() const noexcept { return cfg_; }
  mlp_policy<S>& policy() noexcept { return policy_; }
  const mlp_policy<S>& policy() const noexcept { return policy_; }
  Optimizer& optimizer() noexcept { return opt_; }
  const Optimizer& optimizer() const noexcept { return opt_; }
  const Loss& loss() const noexcept { return loss_; }
  index step() const noexcept { return step_; }
  bool done() const noexcept { return step_ >= cfg_.steps; }
  /// The phase of the next step: "bc" or "cpl".
  const char* phase() const noexcept { return is_bc_step(step_) ? "bc" : "cpl"; }
  index segment_length() const noexcept { return batch_.segment_length(); }
  index pair_count() const noexcept { return batch_.pair_count(); }
  /// The alpha in use and, with `alpha_target > 0`, how it was chosen.
  const alpha_choice& alpha_state() const noexcept { return alpha_; }

  /// Learning rate of the update at step s.
  double learning_rate_at(index s) const noexcept {
    if (cfg_.algo == algorithm::bc || s < cfg_.bc_steps || cfg_.bc_steps == 0 || cfg_.warmup_steps == 0)
      return cfg_.lr;
    const double k = static_cast<double>(s - cfg_.bc_steps + 1);
    return cfg_.lr * std::min(1.0, k / static_cast<double>(cfg_.warmup_steps));
  }

  /// Runs one update.
  step_stats train_step() {
    if (alpha_pending()) choose_alpha();  // no BC phase: before the first update
    step_stats st;
    st.step = step_;
    st.bc_phase = is_bc_step(step_);
    st.alpha = cfg_.cpl.alpha;
    batch_.gather(sampler_.next());
    const matrix<S>& mu = policy_.forward_train(batch_.obs, dropout_rng_);
    squared_error_log_likelihood<S>(mu, batch_.act, diff_, logp_);
    const std::span<const S> y(batch_.y), w(batch_.w);
    st.bc_loss = bc_.value_and_gradient(logp_, y, d_bc_);
    const cpl_batch_stats bs = cpl_.batch_stats(logp_, y, w);
    st.accuracy = bs.accuracy;
    st.score_mean = bs.score_mean;
    st.score_std = bs.score_std;
    st.logit_mean = bs.logit_mean;
    st.saturated = bs.saturated;
    if (st.bc_phase) {
      st.loss = st.bc_loss;
      d_logp_ = d_bc_;
    } else {
      st.cpl_loss = loss_.value_and_gradient(logp_, y, w, d_logp_);
      st.loss = st.cpl_loss;
      if (cfg_.bc_coeff > 0) {
        st.loss += cfg_.bc_coeff * st.bc_loss;
        d_logp_ += static_cast<S>(cfg_.bc_coeff) * d_bc_;
      }
    }
    squared_error_backward<S>(diff_, d_logp_, d_mu_);
    policy_.backward(d_mu_, grad_);
    double g2 = 0;
    for (const S g : grad_) g2 += static_cast<double>(g) * static_cast<double>(g);
    st.grad_norm = std::sqrt(g2);
    st.lr = learning_rate_at(step_);
    opt_.set_learning_rate(st.lr);
    opt_.step(policy_.parameters(), grad_);
    if (cfg_.algo == algorithm::cpl && step_ == cfg_.bc_steps - 1) opt_.reset();  // CPL recreates Adam
    ++step_;
    if (alpha_pending()) choose_alpha();  // the BC phase has just ended
    return st;
  }

  /// Runs until `config().steps` updates are done or a callback stops it. Callbacks are any
  /// objects; each optional hook is used when present:
  /// `on_begin(trainer&)`, `on_step(trainer&, const step_stats&)` or `on_step(const step_stats&)`,
  /// `bool should_stop()`, `on_end(trainer&)`.
  /// @return the number of updates run by this call.
  template <class... Callbacks>
  index run(Callbacks&... cbs) {
    (call_begin(cbs), ...);
    const index first = step_;
    while (!done()) {
      [[maybe_unused]] const step_stats st = train_step();
      (call_step(cbs, st), ...);
      if ((call_stop(cbs) || ...)) break;
    }
    (call_end(cbs), ...);
    return step_ - first;
  }

  /// State beside weights and moments (checkpoints).
  trainer_state state() const {
    return {step_, dropout_rng_.state(), sampler_.epoch(), sampler_.cursor(), cfg_.cpl.alpha};
  }
  /// Restores the state; with `alpha_target > 0` and the BC phase over, `s.alpha` is the alpha
  /// chosen then (a fixed alpha stays the configured one).
  void restore(const trainer_state& s) {
    if (!(s.step >= 0)) [[unlikely]]
      throw usage_error("step", "must be >= 0");
    if (cfg_.algo == algorithm::cpl && cfg_.alpha_target > 0 && (s.step > cfg_.bc_steps || (s.step == cfg_.bc_steps && cfg_.bc_steps > 0))) {
      if (!(std::isfinite(s.alpha) && s.alpha > 0)) [[unlikely]]
        throw usage_error("alpha", "the restored alpha must be positive, got " + std::to_string(s.alpha));
      set_alpha(s.alpha);
      alpha_ = {true, s.alpha, cfg_.alpha_target / s.alpha, 0, cfg_.bc_steps};
    }
    step_ = s.step;
    dropout_rng_.set_state(s.dropout_rng);
    sampler_.restore(s.sampler_epoch, s.sampler_cursor);
  }

 private:
  bool is_bc_step(index s) const noexcept { return cfg_.algo == algorithm::bc || s < cfg_.bc_steps; }
  bool alpha_pending() const noexcept {
    return !alpha_.chosen && cfg_.algo == algorithm::cpl && cfg_.alpha_target > 0 && step_ == cfg_.bc_steps;
  }
  /// The chosen alpha reaches both the optimised loss and the logged statistics (`cpl_`).
  void set_alpha(double a) {
    cfg_.cpl.alpha = a;
    cpl_ = cpl_loss(cfg_.cpl);
    if constexpr (std::is_same_v<Loss, cpl_loss>) {
      loss_ = cpl_loss(cfg_.cpl);
    } else if constexpr (requires(Loss& l) { l.set_alpha(a); }) {
      loss_.set_alpha(a);
    } else {
      throw usage_error("alpha", "auto needs CPL's loss (or a loss with set_alpha); this trainer's loss has no alpha");
    }
  }

  /// alpha = target / median_k |sum_t gamma^t log pi(segment k)| over all training segments,
  /// measured in batches of the training shape (no buffer changes size), in training mode with
  /// dropout masks from stream 2 of the seed.
  void choose_alpha() {
    const index b = batch_.batch_size(), n = batch_.pair_count(), l = batch_.segment_length();
    std::vector<index> idx(static_cast<std::size_t>(b));
    std::vector<double> sums;
    sums.reserve(static_cast<std::size_t>(2 * n));
    rng g = rng::stream(cfg_.seed, 2);
    for (index first = 0; first < n; first += b) {
      const index real = std::min(b, n - first);
      for (index k = 0; k < b; ++k) idx[static_cast<std::size_t>(k)] = (first + k) % n;  // the tail wraps round
      batch_.gather(idx);
      const matrix<S>& mu = policy_.forward_train(batch_.obs, g);
      squared_error_log_likelihood<S>(mu, batch_.act, diff_, logp_);
      for (const index k0 : {index{0}, b})
        for (index k = k0; k < k0 + real; ++k) {
          double s = 0, d = 1;
          for (index t = 0; t < l; ++t) {
            s += d * static_cast<double>(logp_(t, k));
            d *= cfg_.cpl.discount;
          }
          sums.push_back(std::abs(s));
        }
    }
    const std::size_t m = sums.size() / 2;
    std::nth_element(sums.begin(), sums.begin() + static_cast<std::ptrdiff_t>(m), sums.end());
    double median = sums[m];
    if (sums.size() % 2 == 0) median = 0.5 * (median + *std::max_element(sums.begin(), sums.begin() + static_cast<std::ptrdiff_t>(m)));
    if (!(std::isfinite(median) && median > 0)) [[unlikely]]
      throw usage_error("alpha", "auto: the median |sum log pi| over the training segments is " + std::to_string(median) +
                           " (the policy reproduces the data exactly?); use a fixed alpha");
    set_alpha(cfg_.alpha_target / median);
    alpha_ = {true, cfg_.cpl.alpha, median, static_cast<index>(sums.size()), step_};
  }

  static mlp_policy<S> make_policy(const trajectory_dataset<S>& ds, const train_config& c) {
    mlp_config m;
    m.observation_dim = ds.observation_dim();
    m.action_dim = ds.action_dim();
    m.hidden = c.hidden;
    m.dropout = c.dropout;
    rng g = rng::stream(c.seed, 0);
    return mlp_policy<S>(m, g);
  }

  template <class C>
  void call_begin(C& c) {
    if constexpr (requires { c.on_begin(*this); }) c.on_begin(*this);
  }
  template <class C>
  void call_step(C& c, const step_stats& st) {
    if constexpr (requires { c.on_step(*this, st); })
      c.on_step(*this, st);
    else if constexpr (requires { c.on_step(st); })
      c.on_step(st);
  }
  template <class C>
  bool call_stop(C& c) {
    if constexpr (requires { { c.should_stop() } -> std::convertible_to<bool>; })
      return static_cast<bool>(c.should_stop());
    else
      return false;
  }
  template <class C>
  void call_end(C& c) {
    if constexpr (requires { c.on_end(*this); }) c.on_end(*this);
  }

  train_config cfg_;
  std::vector<training_pair> pairs_;
  pair_batch<S> batch_;
  epoch_sampler sampler_;
  mlp_policy<S> policy_;
  Optimizer opt_;
  Loss loss_;
  cpl_loss cpl_;  ///< CPL's logged accuracy
  bc_loss bc_;
  rng dropout_rng_;
  alpha_choice alpha_;
  index step_ = 0;
  matrix<S> diff_, logp_, d_logp_, d_bc_, d_mu_;
  std::vector<S> grad_;
};

PLARE_END_NAMESPACE

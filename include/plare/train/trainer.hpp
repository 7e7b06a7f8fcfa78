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
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/loss/bc.hpp"
#include "plare/loss/cpl.hpp"
#include "plare/loss/likelihood.hpp"
#include "plare/nn/mlp_policy.hpp"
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
};

/// The mutable state beside weights and moments, for checkpoints.
struct trainer_state {
  index step = 0;                ///< next step to run
  rng::state_type dropout_rng{};
  std::int64_t sampler_epoch = 0;
  index sampler_cursor = 0;
};

/// Trains an `mlp_policy<S>` on labelled pairs of a trajectory dataset. The dataset and the
/// pairs must outlive the trainer. Same seed, same data: the same weights bit for bit.
template <Real S>
class trainer {
 public:
  /// @throws config_error for a bad configuration, empty or inconsistent pairs, or a batch
  ///         larger than the number of pairs.
  trainer(train_config cfg, const trajectory_dataset<S>& ds, std::vector<training_pair> pairs)
      : cfg_((cfg.validate(), std::move(cfg))),
        pairs_(std::move(pairs)),
        batch_(ds, pairs_, cfg_.batch),
        sampler_(static_cast<index>(pairs_.size()), cfg_.batch, cfg_.seed ^ 0x5A3B1E5D0C9F7A21ull),
        policy_(make_policy(ds, cfg_)),
        opt_(adam_options{.learning_rate = cfg_.lr, .weight_decay = cfg_.weight_decay}),
        cpl_(cfg_.cpl),
        bc_(cfg_.bc_on),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {
    const index n = 2 * batch_.batch_size() * batch_.segment_length();
    logp_.resize(batch_.segment_length(), 2 * batch_.batch_size());
    d_logp_.resize(logp_.rows(), logp_.cols());
    d_bc_.resize(logp_.rows(), logp_.cols());
    d_mu_.resize(ds.action_dim(), n);
    grad_.resize(static_cast<std::size_t>(policy_.parameter_count()));
  }

  // the batch gatherer and the policy keep pointers into the trainer's members
  trainer(const trainer&) = delete;
  trainer& operator=(const trainer&) = delete;

  const train_config& config() const noexcept { return cfg_; }
  mlp_policy<S>& policy() noexcept { return policy_; }
  const mlp_policy<S>& policy() const noexcept { return policy_; }
  adam<S>& optimizer() noexcept { return opt_; }
  const adam<S>& optimizer() const noexcept { return opt_; }
  index step() const noexcept { return step_; }
  bool done() const noexcept { return step_ >= cfg_.steps; }
  /// The phase of the next step: "bc" or "cpl".
  const char* phase() const noexcept { return is_bc_step(step_) ? "bc" : "cpl"; }
  index segment_length() const noexcept { return batch_.segment_length(); }
  index pair_count() const noexcept { return batch_.pair_count(); }

  /// Learning rate of the update at step s.
  double learning_rate_at(index s) const noexcept {
    if (cfg_.algo == algorithm::bc || s < cfg_.bc_steps || cfg_.bc_steps == 0 || cfg_.warmup_steps == 0)
      return cfg_.lr;
    const double k = static_cast<double>(s - cfg_.bc_steps + 1);
    return cfg_.lr * std::min(1.0, k / static_cast<double>(cfg_.warmup_steps));
  }

  /// Runs one update.
  step_stats train_step() {
    step_stats st;
    st.step = step_;
    st.bc_phase = is_bc_step(step_);
    batch_.gather(sampler_.next());
    const matrix<S>& mu = policy_.forward_train(batch_.obs, dropout_rng_);
    squared_error_log_likelihood<S>(mu, batch_.act, diff_, logp_);
    const std::span<const S> y(batch_.y), w(batch_.w);
    st.bc_loss = bc_.value_and_gradient(logp_, y, d_bc_);
    st.accuracy = cpl_.accuracy(logp_, y);
    if (st.bc_phase) {
      st.loss = st.bc_loss;
      d_logp_ = d_bc_;
    } else {
      st.cpl_loss = cpl_.value_and_gradient(logp_, y, w, d_logp_);
      st.loss = st.cpl_loss;
      if (cfg_.bc_coeff > 0) {
        st.loss += cfg_.bc_coeff * st.bc_loss;
        d_logp_ += static_cast<S>(cfg_.bc_coeff) * d_bc_;
      }
    }
    squared_error_backward<S>(diff_, d_logp_, d_mu_);
    policy_.backward(d_mu_, grad_);
    st.lr = learning_rate_at(step_);
    opt_.set_learning_rate(st.lr);
    opt_.step(policy_.parameters(), grad_);
    if (cfg_.algo == algorithm::cpl && step_ == cfg_.bc_steps - 1) opt_.reset();  // CPL recreates Adam
    ++step_;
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
    return {step_, dropout_rng_.state(), sampler_.epoch(), sampler_.cursor()};
  }
  void restore(const trainer_state& s) {
    if (!(s.step >= 0)) [[unlikely]]
      throw config_error("step", "must be >= 0");
    step_ = s.step;
    dropout_rng_.set_state(s.dropout_rng);
    sampler_.restore(s.sampler_epoch, s.sampler_cursor);
  }

 private:
  bool is_bc_step(index s) const noexcept { return cfg_.algo == algorithm::bc || s < cfg_.bc_steps; }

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
  adam<S> opt_;
  cpl_loss cpl_;
  bc_loss bc_;
  rng dropout_rng_;
  index step_ = 0;
  matrix<S> diff_, logp_, d_logp_, d_bc_, d_mu_;
  std::vector<S> grad_;
};

PLARE_END_NAMESPACE

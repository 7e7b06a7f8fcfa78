// SPDX-License-Identifier: MIT
/// @file train/trainer.hpp
/// @brief The generic trainer `basic_trainer<Policy, Algorithm, Optimizer, Schedule, Filter>`,
///        the program's `trainer<S>` (CPL or BC by configuration), PLARE's defaults and callbacks.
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
#include "plare/train/algorithms.hpp"
#include "plare/train/batch.hpp"
#include "plare/train/schedule.hpp"
#include "plare/train/step.hpp"
#include "plare/concepts/algorithm.hpp"
#include "plare/concepts/policy.hpp"
#include "plare/concepts/schedule.hpp"
#include "plare/concepts/label_filter.hpp"
#include "plare/filter/label_filters.hpp"

PLARE_BEGIN_NAMESPACE

/// cpl, bc and sft run on `trainer<S>`; iql and rlvlmf on `iql_trainer<S>` (train/iql.hpp).
enum class algorithm { cpl, bc, sft, iql, rlvlmf };

inline const char* to_string(algorithm a) noexcept {
  switch (a) {
    case algorithm::cpl:
      return "cpl";
    case algorithm::bc:
      return "bc";
    case algorithm::sft:
      return "sft";
    case algorithm::iql:
      return "iql";
    case algorithm::rlvlmf:
      return "rlvlmf";
  }
  return "?";
}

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

/// The scale of IQL's rewards for a task's data: CPL's IQL ran on MetaWorld's dense reward / 10
/// (algorithm.md C), so 0.1 on the four Sawyer tasks (whose rewards lie in MetaWorld's [0, 10]),
/// 1 on any other. Measured (drawer-open, budget C, 4000 updates, seed 1): IQL on true rewards
/// read 4 % at scale 1 and 64 % at 0.1 (examples/docs/baselines.md).
inline double reward_scale(std::string_view task) noexcept {
  return task == "drawer-open" || task == "plate-slide" || task == "sweep-into" ||
                 task == "door-open"
             ? 0.1
             : 1.0;
}
}  // namespace paper

/// Everything that decides a training run (stored in every checkpoint). The defaults are
/// PLARE's (`paper::`), with dropout 0.25 when no task is known (`paper::dropout(task)` gives
/// the per-task value).
struct train_config {
  algorithm algo = algorithm::cpl;
  std::vector<index> hidden{512, 512};
  double dropout = 0.25;
  /// The policy's training products: float, or bf16 with float sums and float master weights
  /// (mlp_config::precision; float policies only). The baselines' critics and reward models
  /// stay float.
  compute_precision precision = compute_precision::fp32;
  cpl_options cpl{};                 ///< alpha, contrastive bias lambda, discount gamma
  double bc_coeff = 0.0;             ///< CPL-BC: weight of the BC term in the CPL phase
  bc_data bc_on = bc_data::all;      ///< BC on all segments or on the preferred ones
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
  // the baselines (issue 19): RL-VLM-F's reward model and IQL (PLARE's configs/rlvlmf.yaml)
  index reward_steps = 50000;  ///< rlvlmf: reward-model updates before IQL (within `steps`)
  std::vector<index> reward_hidden{512, 512};
  index reward_ensemble = 1;
  std::vector<index> critic_hidden{512, 512};
  double expectile = 0.7;
  double beta = 1.0 / 3.0;
  double iql_discount = 0.99;
  double polyak = 0.005;
  double critic_lr = 3e-4;
  index iql_batch = 96;        ///< transitions per IQL update
  double reward_scale = 1;     ///< iql, rlvlmf: IQL's reward is this times the data's (iql_options)
  bool whole_dataset = false;  ///< IQL on every transition, not the labelled segments' only
  /// Where IQL's rewards come from: "dataset", or "similarity:<embedder>:clip<k>:<text>" (the
  /// rewards were replaced before training; recorded so a resume checks them)
  std::string rewards = "dataset";

  /// Whether CPL's learning rate reaches its base value within `steps` (the warm-up ends with the
  /// update of step bc_steps + warmup_steps - 1). True when there is no warm-up at all.
  bool warmup_finishes() const noexcept {
    return algo != algorithm::cpl || bc_steps == 0 || warmup_steps == 0 ||
           bc_steps + warmup_steps <= steps;
  }

  /// PLARE's proportions for a run of `total` updates: the BC phase 40% (200k of 500k), the
  /// warm-up 2% (10k of 500k), at least one step each.
  void scale_schedule(index total) noexcept {
    steps = total;
    bc_steps = std::max<index>(1, (total * paper::bc_steps + paper::steps / 2) / paper::steps);
    warmup_steps =
        std::max<index>(1, (total * paper::warmup_steps + paper::steps / 2) / paper::steps);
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
      throw usage_error("alpha_target", "must be positive and finite (or 0: fixed alpha), got " +
                                            std::to_string(alpha_target));
    if (algo == algorithm::rlvlmf && !(reward_steps >= 0 && reward_steps <= steps)) [[unlikely]]
      throw usage_error("reward_steps", "must lie in [0, steps = " + std::to_string(steps) +
                                            "], got " + std::to_string(reward_steps));
    if (!(reward_ensemble > 0)) [[unlikely]]
      throw usage_error("reward_ensemble",
                        "must be positive, got " + std::to_string(reward_ensemble));
    if (!(iql_batch > 0)) [[unlikely]]
      throw usage_error("iql_batch", "must be positive, got " + std::to_string(iql_batch));
    if (!(std::isfinite(reward_scale) && reward_scale > 0)) [[unlikely]]
      throw usage_error("reward_scale",
                        "must be positive and finite, got " + std::to_string(reward_scale));
  }

  /// Refuses a CPL schedule whose warm-up cannot end within `steps` (`plare train` calls it: a
  /// run's `steps` is its length there). Not part of `validate()`, because a library user may
  /// run a trainer in pieces, setting `steps` to where a piece stops.
  /// @throws usage_error naming warmup_steps and the numbers.
  void validate_schedule() const {
    if (!warmup_finishes()) [[unlikely]]
      throw usage_error(
          "warmup_steps",
          std::to_string(warmup_steps) + " warm-up steps after " + std::to_string(bc_steps) +
              " BC steps end at update " + std::to_string(bc_steps + warmup_steps) +
              ", but the run has " + std::to_string(steps) +
              " updates, so the learning rate would never reach " + std::to_string(lr) +
              "; give more steps, fewer BC or warm-up steps, or scale the "
              "schedule to PLARE's proportions (40% BC, 2% warm-up)");
  }
};

namespace detail {
/// `A::loss_type`, or a placeholder for algorithms without a preference loss.
struct no_preference_loss {};
template <class A>
struct loss_type_of {
  using type = no_preference_loss;
};
template <class A>
requires requires { typename A::loss_type; }
struct loss_type_of<A> {
  using type = typename A::loss_type;
};
template <class T>
struct is_mlp_policy : std::false_type {};
template <Real S>
struct is_mlp_policy<mlp_policy<S>> : std::true_type {};

/// Binary search for the first update of the phase of update `k` (phases never go back).
template <class Sched>
index phase_begin(const Sched& s, index k) {
  const index p = s.phase(k);
  index lo = 0, hi = k;  // the answer lies in [lo, hi]
  while (lo < hi) {
    const index mid = lo + (hi - lo) / 2;
    if (s.phase(mid) == p)
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}
}  // namespace detail

/// The parts a `train_config` describes, for the trainers built from one (the program's, and
/// `trainer<S>`): the policy, the shared pair options, CPL's options and the schedule.
template <Real S>
mlp_policy<S> make_policy(const trajectory_dataset<S>& ds, const train_config& c) {
  mlp_config m;
  m.observation_dim = ds.observation_dim();
  m.action_dim = ds.action_dim();
  m.hidden = c.hidden;
  m.dropout = c.dropout;
  m.precision = c.precision;
  rng g = rng::stream(c.seed, 0);
  return mlp_policy<S>(m, g);
}
inline pair_algorithm_options pair_options(const train_config& c) noexcept {
  return {.batch = c.batch, .seed = c.seed, .stats = c.cpl, .bc_on = c.bc_on};
}
inline cpl_algorithm_options cpl_options_of(const train_config& c) noexcept {
  return {.bc_coeff = c.bc_coeff, .alpha_target = c.alpha_target};
}
/// CPL's two phases (`algo = cpl`), BC's constant rate (`algo = bc`), or SFT's two BC phases
/// (`algo = sft`: the optimizer restarts at the switch, as after CPL's BC phase; no warm-up).
inline two_phase_schedule make_schedule(const train_config& c) noexcept {
  if (c.algo == algorithm::sft) return two_phase_schedule{c.lr, c.bc_steps, 0};
  return c.algo == algorithm::bc ? two_phase_schedule::constant(c.lr)
                                 : two_phase_schedule{c.lr, c.bc_steps, c.warmup_steps};
}
/// BC, SFT or CPL with `loss`, as `c.algo` says.
/// @throws usage_error for iql and rlvlmf (`iql_trainer`).
template <Real S, class Loss>
configured_algorithm<S, Loss> make_algorithm(const train_config& c, const trajectory_dataset<S>& ds,
                                             std::vector<training_pair> pairs, Loss loss) {
  if (c.algo == algorithm::iql || c.algo == algorithm::rlvlmf) [[unlikely]]
    throw usage_error("algo", std::string(to_string(c.algo)) +
                                  " runs on iql_trainer (plare/train/iql.hpp), not trainer");
  if (c.algo == algorithm::bc)
    return configured_algorithm<S, Loss>(bc_algorithm<S>(ds, std::move(pairs), pair_options(c)));
  if (c.algo == algorithm::sft)
    return configured_algorithm<S, Loss>(sft_algorithm<S>(ds, std::move(pairs), pair_options(c)));
  return configured_algorithm<S, Loss>(cpl_algorithm<S, Loss>(ds, std::move(pairs), pair_options(c),
                                                              std::move(loss), cpl_options_of(c)));
}

/// Trains a `Policy` with an `Algorithm`, an `Optimizer` and a `Schedule`, using nothing but
/// those concepts: for update k it asks the schedule for the rate and phase, sets the rate on the
/// optimizer, lets the algorithm run the update, and restarts the optimizer where the schedule
/// says. `Filter` (a `LabelFilter`) turns a preference dataset into the training pairs when the
/// trainer is built from one. Same seed, same data: the same weights bit for bit.
///
/// `cfg` describes the run for checkpoints and logs (`steps`, `seed`: the dropout stream is
/// stream 1 of the seed); the components passed in are what runs. `trainer<S, Loss, Optimizer>`
/// is the one the program uses: CPL or BC chosen by `cfg.algo` at run time.
// Schedule = two_phase_schedule, Filter = ignore_equal (plare/fwd.hpp)
template <class Policy, class Algorithm, class Optimizer, class Schedule, class Filter>
class basic_trainer {
  // a wrong type fails here, with one sentence, instead of deep inside train_step
  static_assert(check_policy<Policy>());
  static_assert(DifferentiablePolicy<Policy>,
                "plare: the trainer needs a DifferentiablePolicy (parameters(), forward_train(), "
                "backward())");
  static_assert(check_optimizer<Optimizer, typename Policy::scalar_type>());
  static_assert(check_schedule<Schedule>());
  static_assert(check_label_filter<Filter>());
  static_assert(check_algorithm<Algorithm, Policy, Optimizer>());

 public:
  using scalar_type = typename Policy::scalar_type;
  using S = scalar_type;
  using policy_type = Policy;
  using algorithm_type = Algorithm;
  using optimizer_type = Optimizer;
  using schedule_type = Schedule;
  using filter_type = Filter;
  using loss_type = typename detail::loss_type_of<Algorithm>::type;

  /// The general form: every component given.
  basic_trainer(train_config cfg, Policy policy, Algorithm algo, Optimizer opt, Schedule sched)
      : cfg_(std::move(cfg)),
        policy_(std::move(policy)),
        algo_(std::move(algo)),
        opt_(std::move(opt)),
        sched_(std::move(sched)),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {}

  /// CPL's loss (or BC) and Adam from the configuration.
  /// @throws usage_error for a bad configuration, empty or inconsistent pairs, or a batch
  ///         larger than the number of pairs.
  basic_trainer(train_config cfg, const trajectory_dataset<S>& ds,
                std::vector<training_pair>
                    pairs) requires(detail::is_mlp_policy<Policy>::value&&
                                        std::same_as<Algorithm, configured_algorithm<S, cpl_loss>>&&
                                            std::same_as<Optimizer, adam<S>>&&
                                                std::same_as<Schedule, two_phase_schedule>)
      : cfg_((cfg.validate(), std::move(cfg))),
        policy_(make_policy<S>(ds, cfg_)),
        algo_(make_algorithm<S>(cfg_, ds, std::move(pairs), cpl_loss(cfg_.cpl))),
        opt_(adam_options{.learning_rate = cfg_.lr, .weight_decay = cfg_.weight_decay}),
        sched_(make_schedule(cfg_)),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {}

  /// The pairs `filter` makes of `prefs` (`make_training_pairs`), then as above.
  basic_trainer(
      train_config cfg, const trajectory_dataset<S>& ds, const preference_dataset& prefs,
      Filter filter = {}) requires(detail::is_mlp_policy<Policy>::value&&
                                       std::same_as<Algorithm, configured_algorithm<S, cpl_loss>>&&
                                           std::same_as<Optimizer, adam<S>>&&
                                               std::same_as<Schedule, two_phase_schedule>)
      : basic_trainer(std::move(cfg), ds, make_training_pairs(prefs, filter)) {}

  /// A given preference loss and optimizer; the optimizer's learning rate is set from the
  /// schedule (`cfg.lr`, warm-up) before every update.
  basic_trainer(train_config cfg, const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
                loss_type loss,
                Optimizer optimizer) requires(detail::is_mlp_policy<Policy>::value&&
                                                  std::same_as<Algorithm,
                                                               configured_algorithm<S, loss_type>>&&
                                                      std::same_as<Schedule, two_phase_schedule>)
      : cfg_((cfg.validate(), std::move(cfg))),
        policy_(make_policy<S>(ds, cfg_)),
        algo_(make_algorithm<S>(cfg_, ds, std::move(pairs), std::move(loss))),
        opt_(std::move(optimizer)),
        sched_(make_schedule(cfg_)),
        dropout_rng_(rng::stream(cfg_.seed, 1)) {}

  // the algorithm's batch gatherer and the policy keep pointers into each other's buffers
  basic_trainer(const basic_trainer&) = delete;
  basic_trainer& operator=(const basic_trainer&) = delete;

  const train_config& config() const noexcept { return cfg_; }
  Policy& policy() noexcept { return policy_; }
  const Policy& policy() const noexcept { return policy_; }
  Optimizer& optimizer() noexcept { return opt_; }
  const Optimizer& optimizer() const noexcept { return opt_; }
  Algorithm& algorithm() noexcept { return algo_; }
  const Algorithm& algorithm() const noexcept { return algo_; }
  const Schedule& schedule() const noexcept { return sched_; }
  index step() const noexcept { return step_; }
  bool done() const noexcept { return step_ >= cfg_.steps; }
  /// The phase of the next step, as the algorithm names it ("bc" or "cpl").
  const char* phase() const { return algo_.phase_name(sched_.phase(step_)); }
  /// Learning rate of the update at step s.
  double learning_rate_at(index s) const { return sched_.learning_rate(s); }

  /// The preference loss: `cpl_algorithm` gives a reference, `configured_algorithm` a pointer
  /// (null in a BC run).
  decltype(auto) loss() const noexcept requires requires(const Algorithm& a) { a.loss(); }
  { return algo_.loss(); }
  index segment_length() const requires requires(const Algorithm& a) { a.segment_length(); }
  { return algo_.segment_length(); }
  index pair_count() const requires requires(const Algorithm& a) { a.pair_count(); }
  { return algo_.pair_count(); }
  /// The alpha in use and, with `alpha_target > 0`, how it was chosen.
  alpha_choice alpha_state() const requires requires(const Algorithm& a) { a.alpha_state(); }
  { return algo_.alpha_state(); }

  /// Runs one update.
  step_stats train_step();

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
    trainer_state s;
    s.step = step_;
    s.dropout_rng = dropout_rng_.state();
    algo_.save_state(s);
    return s;
  }
  /// Restores the state; with `alpha_target > 0` and the BC phase over, `s.alpha` is the alpha
  /// chosen then (a fixed alpha stays the configured one).
  void restore(const trainer_state& s);

 private:
  /// `config().cpl.alpha` is the alpha in use (checkpoints store the chosen one there).
  void sync_alpha() {
    if constexpr (requires(const Algorithm& a) { a.alpha_state(); })
      cfg_.cpl.alpha = algo_.alpha_state().alpha;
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
    if constexpr (requires {
                    { c.should_stop() } -> std::convertible_to<bool>;
                  })
      return static_cast<bool>(c.should_stop());
    else
      return false;
  }
  template <class C>
  void call_end(C& c) {
    if constexpr (requires { c.on_end(*this); }) c.on_end(*this);
  }

  train_config cfg_;
  Policy policy_;
  Algorithm algo_;
  Optimizer opt_;
  Schedule sched_;
  rng dropout_rng_;
  index step_ = 0;
  index phase_ = 0, phase_begin_ = 0;
};

// The members that run the algorithm, out of the class: not inline, so an explicit instantiation
// declaration (PLARE_EXTERN_TEMPLATES, below) keeps every translation unit that uses the
// program's trainers from compiling the algorithms, losses and passes they reach again.
template <class Policy, class Algorithm, class Optimizer, class Schedule, class Filter>
step_stats basic_trainer<Policy, Algorithm, Optimizer, Schedule, Filter>::train_step() {
  if (step_ == 0 || sched_.phase(step_) != phase_) {
    phase_ = sched_.phase(step_);
    phase_begin_ = detail::phase_begin(sched_, step_);
  }
  const step_context c{
      step_,        phase_, sched_.phase(step_ + 1), phase_begin_, sched_.learning_rate(step_),
      &dropout_rng_};
  opt_.set_learning_rate(c.lr);
  step_stats st = algo_.update(policy_, opt_, c);
  st.phase = phase_;
  if (sched_.restarts_after(step_)) opt_.reset();  // CPL recreates Adam after its BC phase
  ++step_;
  sync_alpha();
  return st;
}

template <class Policy, class Algorithm, class Optimizer, class Schedule, class Filter>
void basic_trainer<Policy, Algorithm, Optimizer, Schedule, Filter>::restore(
    const trainer_state& s) {
  if (!(s.step >= 0)) [[unlikely]]
    throw usage_error("step", "must be >= 0");
  const index p = sched_.phase(s.step);
  const step_context at{s.step,
                        p,
                        sched_.phase(s.step + 1),
                        detail::phase_begin(sched_, s.step),
                        sched_.learning_rate(s.step),
                        nullptr};
  algo_.restore_state(s, policy_, at);
  step_ = s.step;
  phase_ = p;
  phase_begin_ = at.phase_begin;
  dropout_rng_.set_state(s.dropout_rng);
  sync_alpha();
}

// `trainer<S, Loss = cpl_loss, Optimizer = adam<S>>`, the trainer the program uses, is declared
// in plare/fwd.hpp.

#if defined(PLARE_EXTERN_TEMPLATES)
// compiled once, in plare_instances (cmake/instances.cpp)
extern template class basic_trainer<mlp_policy<float>, configured_algorithm<float, cpl_loss>,
                                    adam<float>, two_phase_schedule, ignore_equal>;
extern template class basic_trainer<mlp_policy<double>, configured_algorithm<double, cpl_loss>,
                                    adam<double>, two_phase_schedule, ignore_equal>;
#endif

/// A trainer's scalar type, for code written over any trainer.
template <class T>
using trainer_scalar_t = typename T::scalar_type;

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file teacher/regret.hpp
/// @brief CPL's oracle score without a learned critic: the segment's return plus the change in
///        the value of a scripted expert, V estimated by rolling the expert out from the stored
///        simulator state to the end of the episode.
///
/// CPL labels its MetaWorld pairs with `rl_sum` = sum_{t=0}^{L-2} r_t + V(s_{L-1}) - V(s_0)
/// (algorithm.md C.2, V from its SAC critic): an advantage, so a segment that moves the world
/// towards success scores high wherever it started, while a partial return mostly says where it
/// started (a segment of an open drawer scores high whatever its actions). CPL's loss assumes
/// exactly such regret-based preferences. Here V(s) = sum_k gamma^k r_{t+k} of the expert's
/// deterministic rollout from s until the episode's horizon (discount 0.99), cached per dataset
/// step and computed on worker threads, each with its own environment.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "plare/concepts/teacher.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/segment.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

/// Where rollout_value runs its extra noisy rollouts.
enum class extra_rollouts_at {
  every_state,     ///< from every state: V(s) is always the best of 1 + K returns
  policy_failures  ///< only from states whose deterministic rollout does not reach success
};

/// V(s) of a scripted policy for the states of one dataset, by rollout, cached per step.
/// Thread-safe: concurrent calls share the cache and take environments from a pool.
template <Real Scalar>
class rollout_value {
 public:
  using make_environment_fn = std::function<any_environment()>;
  using make_policy_fn = std::function<scripted_policy(const any_environment&)>;

  /// @param ds the dataset whose stored states are valued (it must outlive this object and
  ///        have states); @param make_env an environment of the dataset's task and horizon;
  /// @param extra_rollouts, @param rollout_noise V(s) is the largest discounted return of the
  ///        policy's deterministic rollout and `extra_rollouts` more with Gaussian action noise
  ///        of std `rollout_noise` (seeded by the state's step and the rollout's number, so V does
  ///        not depend on threads or order). Why: the environments are deterministic, so every
  ///        rollout's return is that of one action sequence from s, a lower bound on the optimal
  ///        V*(s), and their maximum is a tighter bound. A scripted expert is brittle away from
  ///        its own states (sweep-into's succeeds from 42-52 % of the states a failing behaviour
  ///        passes through), and where V underestimates V* a failing segment that happens to
  ///        move the world into a state the expert handles scores a positive advantage, which no
  ///        action has under V* (examples/docs/mujoco.md, "Why the value-based score misranks").
  /// @param at which states get the extra rollouts. Why not always every state: where the
  ///        policy is already near-optimal the best of K noisy returns adds mostly the noise's
  ///        luck, and not evenly (on plate-slide it raises V most at the expert's own opening
  ///        states, and CPL on those labels no longer beats BC: examples/experiments/RESULTS.md,
  ///        plate-slide). With `policy_failures` a state whose deterministic rollout succeeds
  ///        keeps that rollout's return, and only the states the policy cannot finish from,
  ///        where its value is the underestimate, get the best of 1 + K.
  rollout_value(const trajectory_dataset<Scalar>& ds, make_environment_fn make_env,
                make_policy_fn make_policy, double discount = 0.99, int extra_rollouts = 0,
                double rollout_noise = 0.3, extra_rollouts_at at = extra_rollouts_at::every_state)
      : ds_(&ds),
        make_env_(std::move(make_env)),
        make_policy_(std::move(make_policy)),
        discount_(discount),
        extra_rollouts_(extra_rollouts),
        rollout_noise_(rollout_noise),
        at_(at),
        cache_(static_cast<std::size_t>(ds.step_count())) {
    detail::require(discount > 0 && discount <= 1, "discount",
                    "must be in (0, 1], got " + std::to_string(discount));
    detail::require(extra_rollouts >= 0, "value_rollouts",
                    "must be >= 0, got " + std::to_string(extra_rollouts));
    detail::require(extra_rollouts == 0 || (std::isfinite(rollout_noise) && rollout_noise > 0),
                    "value_noise", "must be finite and > 0, got " + std::to_string(rollout_noise));
    detail::require(ds.has_states(), "score",
                    "the regret score rolls the expert out from stored simulator states, and the "
                    "dataset has none");
    for (auto& c : cache_)
      c.store(std::numeric_limits<double>::quiet_NaN(), std::memory_order_relaxed);
    // check now, with a clear message, that the task's environment restores these states
    auto env = acquire();
    detail::require(env->env.stateful() && env->env.state_dim() == ds.state_dim(), "score", [&] {
      return "the dataset's states have " + std::to_string(ds.state_dim()) +
             " values, its task's environment " +
             std::to_string(env->env.stateful() ? env->env.state_dim() : 0);
    });
    release(std::move(env));
  }

  rollout_value(const rollout_value&) = delete;
  rollout_value& operator=(const rollout_value&) = delete;

  double discount() const noexcept { return discount_; }
  int extra_rollouts() const noexcept { return extra_rollouts_; }
  double rollout_noise() const noexcept { return rollout_noise_; }
  extra_rollouts_at extra_rollouts_from() const noexcept { return at_; }
  const trajectory_dataset<Scalar>& dataset() const noexcept { return *ds_; }

  /// V of the state stored at global step `step` of the dataset.
  double value(index step) const {
    detail::require(step >= 0 && step < ds_->step_count(), "step", [&] {
      return "step " + std::to_string(step) + " is outside the dataset's " +
             std::to_string(ds_->step_count());
    });
    auto& slot = cache_[static_cast<std::size_t>(step)];
    const double v = slot.load(std::memory_order_acquire);
    if (!std::isnan(v)) {
      hits_.fetch_add(1, std::memory_order_relaxed);
      return v;
    }
    auto env = acquire();
    const double r = rollout(*env, step);
    release(std::move(env));
    slot.store(r, std::memory_order_release);
    return r;
  }

  /// Computes V for `steps` (global dataset steps) not cached yet on `threads` worker threads
  /// (0: the hardware's); the values do not depend on the thread count.
  void prefetch(std::span<const index> steps, unsigned threads = 0) const {
    std::vector<index> todo;
    todo.reserve(steps.size());
    for (index s : steps)
      if (s >= 0 && s < ds_->step_count() &&
          std::isnan(cache_[static_cast<std::size_t>(s)].load(std::memory_order_relaxed)))
        todo.push_back(s);
    std::sort(todo.begin(), todo.end());
    todo.erase(std::unique(todo.begin(), todo.end()), todo.end());
    if (todo.empty()) return;
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    threads = static_cast<unsigned>(std::min<std::size_t>(threads, todo.size()));
    std::atomic<std::size_t> next{0};
    std::mutex err_mutex;
    std::exception_ptr err;
    auto work = [&] {
      try {
        while (true) {
          const std::size_t i = next.fetch_add(1);
          if (i >= todo.size()) break;
          (void)value(todo[i]);
        }
      } catch (...) {
        std::lock_guard lock(err_mutex);
        if (!err) err = std::current_exception();
        next.store(todo.size());
      }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (err) std::rethrow_exception(err);
  }

  /// The first and last state of every segment of `pairs`, for `prefetch`.
  std::vector<index> segment_ends(std::span<const pair_ref> pairs) const {
    std::vector<index> out;
    out.reserve(4 * pairs.size());
    for (const auto& p : pairs)
      for (const auto& s : {p.first, p.second}) {
        const segment_view<Scalar> v(*ds_, s);
        out.push_back(v.global_begin());
        out.push_back(v.global_begin() + v.length() - 1);
      }
    return out;
  }

  /// Rollouts run, environment steps simulated, cache hits and seconds spent in rollouts
  /// (summed over threads) so far.
  struct statistics {
    index rollouts = 0, steps = 0, hits = 0;
    double seconds = 0;
  };
  statistics stats() const {
    return {rollouts_.load(), steps_.load(), hits_.load(),
            static_cast<double>(nanos_.load()) * 1e-9};
  }

 private:
  struct pooled {
    any_environment env;
    scripted_policy policy;
    vector<double> action;
  };

  std::unique_ptr<pooled> acquire() const {
    {
      std::lock_guard lock(pool_mutex_);
      if (!pool_.empty()) {
        auto p = std::move(pool_.back());
        pool_.pop_back();
        return p;
      }
    }
    auto env = make_env_();
    auto pol = make_policy_(env);
    const index A = env.action_dim();
    return std::make_unique<pooled>(pooled{std::move(env), std::move(pol), vector<double>(A)});
  }
  void release(std::unique_ptr<pooled> p) const {
    std::lock_guard lock(pool_mutex_);
    pool_.push_back(std::move(p));
  }

  /// The best of the deterministic rollout and the noisy ones from the state at `step` (the
  /// noisy ones only where the deterministic one fails, with extra_rollouts_at::policy_failures).
  double rollout(pooled& p, index step) const {
    const auto first = rollout_once(p, step, 0);
    if (at_ == extra_rollouts_at::policy_failures && first.success) return first.value;
    double best = first.value;
    for (int k = 1; k <= extra_rollouts_; ++k)
      best = std::max(best, rollout_once(p, step, k).value);
    return best;
  }

  struct rollout_result {
    double value;  ///< the discounted return to the episode's end
    bool success;  ///< the task's success rule held after some step of the rollout
  };

  /// Rollout `k` from the state at `step`: the policy's own actions for k = 0, with N(0,
  /// rollout_noise^2) added to each action component (clipped to [-1, 1]) for k > 0.
  rollout_result rollout_once(pooled& p, index step, int k) const {
    const auto t0 = std::chrono::steady_clock::now();
    const auto col = ds_->states().col(step);
    p.env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
    p.policy.reset();
    auto g = rng::stream(static_cast<std::uint64_t>(step), static_cast<std::uint64_t>(k));
    double v = 0, w = 1;
    bool success = false;
    index n = 0;
    const index limit = p.env.max_episode_steps() + 1;  // the state's own step count ends it sooner
    for (; n < limit; ++n) {
      p.policy.act(p.env.observation(), p.action);
      if (k > 0)
        for (index j = 0; j < p.action.size(); ++j)
          p.action(j) = std::clamp(p.action(j) + rollout_noise_ * normal(g), -1.0, 1.0);
      const step_result r = p.env.step(p.action);
      v += w * r.reward;
      w *= discount_;
      success = success || r.success;
      if (r.done) {
        ++n;
        break;
      }
    }
    rollouts_.fetch_add(1, std::memory_order_relaxed);
    steps_.fetch_add(n, std::memory_order_relaxed);
    nanos_.fetch_add(
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0)
            .count(),
        std::memory_order_relaxed);
    return {v, success};
  }

  const trajectory_dataset<Scalar>* ds_;
  make_environment_fn make_env_;
  make_policy_fn make_policy_;
  double discount_;
  int extra_rollouts_;
  double rollout_noise_;
  extra_rollouts_at at_;
  mutable std::vector<std::atomic<double>> cache_;
  mutable std::mutex pool_mutex_;
  mutable std::vector<std::unique_ptr<pooled>> pool_;
  mutable std::atomic<index> rollouts_{0}, steps_{0}, hits_{0};
  mutable std::atomic<long long> nanos_{0};
};

/// Score = sum_{t=0}^{L-2} r_t + V(s_{L-1}) - V(s_0), CPL's `rl_sum` with V from
/// `rollout_value` (a segment of length 1 scores 0). Segments must come from the value's dataset.
/// Thread-safe.
template <Real Scalar>
struct regret_score {
  std::shared_ptr<const rollout_value<Scalar>> value;

  double operator()(const segment_view<Scalar>& s) const {
    if (&s.dataset() != &value->dataset())
      throw usage_error("score",
                        "the regret score was built for another dataset than this segment's");
    if (s.rewards().cols() != s.length())
      throw usage_error("score",
                        "the regret score needs per-step rewards, and the dataset has none");
    const index L = s.length();
    const double ret = L > 1 ? static_cast<double>(s.rewards().leftCols(L - 1).sum()) : 0.0;
    return ret + value->value(s.global_begin() + L - 1) - value->value(s.global_begin());
  }
  std::string name() const { return "regret"; }
};

/// Score = sum_{t=0}^{L-2} gamma^t r_t + gamma^{L-1} V(s_{L-1}) - V(s_0) = sum_t gamma^t A(s_t,
/// a_t), the discounted advantage of the segment's actions under the expert's V (gamma = V's
/// discount). Why beside `regret_score`: rl_sum mixes an undiscounted return with a discounted V,
/// so it telescopes to sum_t A_t + (1 - gamma) sum_t V(s_{t+1}); with V up to ~900 on the Sawyer
/// tasks (reward up to 10 a step) the second term, "how valuable the states were", dominates, and
/// it shrinks with the time left in the episode (measured on drawer-open: regret agrees with the
/// partial return on 53.6 % of pairs). This score is exactly the segment's loss against
/// following the expert from s_0 (0 for the expert's own deterministic segment, wherever it is
/// in the episode), which is the regret CPL's loss assumes. Thread-safe.
template <Real Scalar>
struct advantage_score {
  std::shared_ptr<const rollout_value<Scalar>> value;

  double operator()(const segment_view<Scalar>& s) const {
    if (&s.dataset() != &value->dataset())
      throw usage_error("score",
                        "the advantage score was built for another dataset than this segment's");
    if (s.rewards().cols() != s.length())
      throw usage_error("score",
                        "the advantage score needs per-step rewards, and the dataset has none");
    const index L = s.length();
    const double g = value->discount();
    double ret = 0, w = 1;
    for (index t = 0; t + 1 < L; ++t, w *= g) ret += w * static_cast<double>(s.rewards()(0, t));
    return ret + w * value->value(s.global_begin() + L - 1) - value->value(s.global_begin());
  }
  std::string name() const { return "advantage"; }
};

PLARE_END_NAMESPACE

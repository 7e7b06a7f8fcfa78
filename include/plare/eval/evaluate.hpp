// SPDX-License-Identifier: MIT
/// @file eval/evaluate.hpp
/// @brief Policy evaluation on any `Environment` (algorithm.md B.4): success rate over N seeded
///        episodes, an episode succeeding if success holds at any step; and CPL's reporting
///        protocol (per-seed moving average over a window, valid mode, mean over seeds, max over
///        time).
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "plare/concepts/environment.hpp"
#include "plare/concepts/policy.hpp"
#include "plare/core/error.hpp"
#include "plare/core/parallel.hpp"
#include "plare/core/rng.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

struct evaluation_result {
  index episodes = 0;
  double success_rate = 0;            ///< fraction of episodes with success at some step
  double mean_return = 0;             ///< mean undiscounted episode return
  std::vector<std::uint8_t> success;  ///< per episode
};

/// Runs `episodes` episodes of `env`; episode e resets from `rng::stream(seed, e)`, so results
/// do not depend on the order or number of earlier episodes. `act(obs, action)` maps the
/// current observation (length D) to an action (length A); `begin_episode()` is called before
/// each episode. An episode runs until `done` (at most `max_episode_steps()`).
namespace detail {
template <Environment E, class Act, class Begin>
evaluation_result evaluate_episodes_impl(E& env, Act&& act, Begin&& begin_episode, index episodes,
                                         std::uint64_t seed);
}  // namespace detail
template <Policy P, Environment E>
evaluation_result evaluate_policy_parallel(const P& policy, std::span<E> envs, index episodes,
                                           std::uint64_t seed);

template <class E, class Act, class Begin>
evaluation_result evaluate_episodes(E& env, Act&& act, Begin&& begin_episode, index episodes,
                                    std::uint64_t seed) {
  static_assert(check_environment<E>());
  if constexpr (Environment<E>)
    return detail::evaluate_episodes_impl(env, std::forward<Act>(act),
                                          std::forward<Begin>(begin_episode), episodes, seed);
  else
    return {};  // not reached: the check failed
}

namespace detail {
struct episode_outcome {
  bool success = false;
  double episode_return = 0;
};

/// Episode `e` of a run seeded `seed`: reset from `rng::stream(seed, e)`, so the outcome
/// depends on nothing but (policy, environment, seed, e), whichever environment object or
/// thread runs it.
template <Environment E, class Act, class Begin>
episode_outcome run_episode(E& env, Act& act, Begin& begin_episode, vector<double>& a, index e,
                            std::uint64_t seed) {
  rng g = rng::stream(seed, static_cast<std::uint64_t>(e));
  begin_episode();
  env.reset(g);
  episode_outcome out;
  for (index t = 0; t < env.max_episode_steps(); ++t) {
    act(env.observation(), a);
    const step_result s = env.step(a);
    out.episode_return += s.reward;
    out.success = out.success || s.success;
    if (s.done) break;
  }
  return out;
}

/// The result from the outcomes in episode order (the same sums for any thread count).
inline evaluation_result summarise(const std::vector<episode_outcome>& outcomes) {
  evaluation_result r;
  r.episodes = static_cast<index>(outcomes.size());
  double total_return = 0;
  index wins = 0;
  for (const auto& o : outcomes) {
    r.success.push_back(o.success ? 1 : 0);
    wins += o.success ? 1 : 0;
    total_return += o.episode_return;
  }
  r.success_rate = static_cast<double>(wins) / static_cast<double>(r.episodes);
  r.mean_return = total_return / static_cast<double>(r.episodes);
  return r;
}
}  // namespace detail

template <Environment E, class Act, class Begin>
evaluation_result detail::evaluate_episodes_impl(E& env, Act&& act, Begin&& begin_episode,
                                                 index episodes, std::uint64_t seed) {
  detail::require(episodes > 0, "episodes",
                  [&] { return "must be positive, got " + std::to_string(episodes); });
  vector<double> a(env.action_dim());
  std::vector<episode_outcome> outcomes(static_cast<std::size_t>(episodes));
  for (index e = 0; e < episodes; ++e)
    outcomes[static_cast<std::size_t>(e)] = run_episode(env, act, begin_episode, a, e, seed);
  return summarise(outcomes);
}

/// The seed of evaluation point `point` of a run seeded `run_seed` (CPL's protocol: every point
/// evaluates fresh episodes). Points differ from each other, the same run seed repeats them, and
/// the training streams of the run (derived from the same seed) are not reused.
inline std::uint64_t evaluation_seed(std::uint64_t run_seed, std::uint64_t point) noexcept {
  rng g = rng::stream(run_seed ^ 0x45564C5345454453ull /* "EVLSEEDS" */, point);
  return g();
}

/// Evaluates a `Policy` (evaluation mode: dropout off, deterministic, actions clamped) on an
/// `Environment`; a type that is neither gets one sentence saying what to add.
template <class P, class E>
evaluation_result evaluate_policy(const P& policy, E& env, index episodes, std::uint64_t seed) {
  static_assert(check_policy<P>());
  static_assert(check_environment<E>());
  if constexpr (Policy<P> && Environment<E>)
    return evaluate_policy_parallel(policy, std::span<E>(&env, 1), episodes, seed);  // one thread
  else
    return {};  // not reached: a check failed
}

/// Parallel evaluation (issue 17; `evaluate_policy` is this on its one environment): the
/// episodes handed out one at a time to one thread per environment in `envs` (each thread steps
/// only its own environment; `act` is const and may be called concurrently). Episode e still resets
/// from `rng::stream(seed, e)` and the sums run in episode order, so the result is identical to the
/// serial run's, bit for bit, for any number of environments. The first exception a thread
/// throws (an environment's, a policy's) is rethrown here after every thread has stopped.
template <Policy P, Environment E>
evaluation_result evaluate_policy_parallel(const P& policy, std::span<E> envs, index episodes,
                                           std::uint64_t seed) {
  using S = typename P::scalar_type;
  detail::require(!envs.empty(), "envs", "no environment to evaluate on");
  detail::require(episodes > 0, "episodes",
                  [&] { return "must be positive, got " + std::to_string(episodes); });
  for (const E& env : envs) {
    detail::require(policy.observation_dim() == env.observation_dim(), "policy",
                    "observation_dim " + std::to_string(policy.observation_dim()) +
                        " does not match the environment's " +
                        std::to_string(env.observation_dim()));
    detail::require(policy.action_dim() == env.action_dim(), "policy",
                    "action_dim " + std::to_string(policy.action_dim()) +
                        " does not match the environment's " + std::to_string(env.action_dim()));
  }
  std::vector<detail::episode_outcome> outcomes(static_cast<std::size_t>(episodes));
  std::atomic<index> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto worker = [&](E& env) {
    try {
      matrix<S> o(env.observation_dim(), 1), out(env.action_dim(), 1);
      vector<double> a(env.action_dim());
      auto act = [&](const vector<double>& obs, vector<double>& act_out) {
        o.col(0) = obs.template cast<S>();
        policy.act(o, out);
        act_out = out.col(0).template cast<double>();
      };
      auto begin = [] {};
      for (index e = next++; e < episodes && !failed; e = next++)
        outcomes[static_cast<std::size_t>(e)] = detail::run_episode(env, act, begin, a, e, seed);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };
  const std::size_t used = std::min(envs.size(), static_cast<std::size_t>(episodes));
  {
    std::vector<std::jthread> threads;
    threads.reserve(used - 1);
    for (std::size_t i = 1; i < used; ++i) threads.emplace_back(worker, std::ref(envs[i]));
    worker(envs[0]);  // this thread is one of the workers
  }                   // joins
  if (error) std::rethrow_exception(error);
  return detail::summarise(outcomes);
}

/// Parallel evaluation on `threads` environments made by `make_env()` (called once per
/// environment, on this thread); see the overload above. `threads` 0: plare's thread count
/// (core/parallel.hpp); 1 runs every episode on this thread.
template <Policy P, class MakeEnv>
requires std::invocable<MakeEnv&> && Environment<std::invoke_result_t<MakeEnv&>> evaluation_result
evaluate_policy_parallel(const P& policy, MakeEnv&& make_env, index episodes, std::uint64_t seed,
                         int threads = 0) {
  using E = std::invoke_result_t<MakeEnv&>;
  if (threads == 0) threads = detail::thread_count();
  const auto n = static_cast<std::size_t>(
      std::clamp<index>(static_cast<index>(threads), 1, std::max<index>(episodes, 1)));
  std::vector<E> envs;
  envs.reserve(n);
  for (std::size_t i = 0; i < n; ++i) envs.push_back(make_env());
  return evaluate_policy_parallel(policy, std::span<E>(envs), episodes, seed);
}

/// Evaluates a scripted policy (an expert, a random policy).
template <Environment E>
evaluation_result evaluate_scripted(scripted_policy& p, E& env, index episodes,
                                    std::uint64_t seed) {
  return evaluate_episodes(
      env, [&](const vector<double>& obs, vector<double>& a) { p.act(obs, a); }, [&] { p.reset(); },
      episodes, seed);
}

/// CPL's reported number: "max average over a window of evaluation points".
struct report_summary {
  double max_mean = 0;    ///< max over time of the across-seed mean of the smoothed curves
  double std_at_max = 0;  ///< across-seed standard deviation (population, numpy's default) there
  index argmax = 0;  ///< index into `mean_curve`; eval point argmax + window - 1 ends the window
  std::vector<double> mean_curve;
};

/// `curves[seed][i]` is the metric at evaluation point i (equal lengths >= window). Each seed's
/// curve is smoothed by a moving average over `window` consecutive points in valid mode (only
/// full windows), the smoothed curves are averaged across seeds, and the max over time is
/// reported with the across-seed std at that point (algorithm.md B.4; the paper: window 8).
inline report_summary cpl_report(const std::vector<std::vector<double>>& curves, index window = 8) {
  detail::require(!curves.empty(), "curves", "no seeds");
  detail::require(window > 0, "window", "must be positive, got " + std::to_string(window));
  const auto n = static_cast<index>(curves.front().size());
  for (const auto& c : curves)
    detail::require(static_cast<index>(c.size()) == n, "curves",
                    "seeds have different numbers of evaluation points");
  detail::require(n >= window, "window",
                  "is " + std::to_string(window) + " but there are only " + std::to_string(n) +
                      " evaluation points");
  const index m = n - window + 1;
  std::vector<std::vector<double>> smooth(curves.size(),
                                          std::vector<double>(static_cast<std::size_t>(m)));
  for (std::size_t s = 0; s < curves.size(); ++s)
    for (index i = 0; i < m; ++i) {
      double sum = 0;
      for (index j = 0; j < window; ++j) sum += curves[s][static_cast<std::size_t>(i + j)];
      smooth[s][static_cast<std::size_t>(i)] = sum / static_cast<double>(window);
    }
  report_summary r;
  r.mean_curve.assign(static_cast<std::size_t>(m), 0.0);
  for (index i = 0; i < m; ++i) {
    double sum = 0;
    for (const auto& c : smooth) sum += c[static_cast<std::size_t>(i)];
    r.mean_curve[static_cast<std::size_t>(i)] = sum / static_cast<double>(smooth.size());
  }
  r.argmax = static_cast<index>(std::max_element(r.mean_curve.begin(), r.mean_curve.end()) -
                                r.mean_curve.begin());
  r.max_mean = r.mean_curve[static_cast<std::size_t>(r.argmax)];
  double var = 0;
  for (const auto& c : smooth) {
    const double d = c[static_cast<std::size_t>(r.argmax)] - r.max_mean;
    var += d * d;
  }
  r.std_at_max = std::sqrt(var / static_cast<double>(smooth.size()));
  return r;
}

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file env/generate.hpp
/// @brief Behaviour-data generation: roll out a mix of scripted policies with action noise in
///        any environment and record a `trajectory_dataset`.
///
/// Recorded per step, aligned as in CPL's datasets (algorithm.md C.2): observation[t] is the
/// observation in which action[t] was taken, state[t] the simulator state before action[t],
/// reward[t] and success[t] follow action[t].
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

/// How behaviour episodes are made.
struct behaviour_options {
  index episodes = 100;
  /// Scripted policies (by the task's names) and their probabilities per episode: the simple
  /// form, each with `noise` and `epsilon`. Ignored when `components` is not empty.
  std::vector<std::pair<std::string, double>> mix{{"expert", 1.0}};
  /// The full mixture (env/behaviour.hpp): policies with their own noise, stopping and offsets.
  std::vector<behaviour_component> components;
  double noise = 0.3;    ///< std of Gaussian noise added to each action component, then clipped
  double epsilon = 0.0;  ///< probability of a uniformly random action at a step
  /// The policy the behaviour's actions are compared with (mean |a - reference(s)|), if the task
  /// has it; empty: none.
  std::string reference = "expert";

  /// `components`, or `mix` in the full form.
  std::vector<behaviour_component> resolved() const {
    if (!components.empty()) return components;
    std::vector<behaviour_component> out;
    for (const auto& [name, w] : mix) {
      behaviour_component c;
      c.policy = name;
      c.weight = w;
      out.push_back(std::move(c));
    }
    return out;
  }
  void validate() const {
    detail::require(episodes > 0, "episodes", "must be positive, got " + std::to_string(episodes));
    detail::require(noise >= 0, "noise", "must be >= 0, got " + std::to_string(noise));
    detail::require(epsilon >= 0 && epsilon <= 1, "epsilon",
                    "must be in [0, 1], got " + std::to_string(epsilon));
    detail::require(!mix.empty() || !components.empty(), "mix", "needs at least one policy");
    for (const auto& [name, w] : mix)
      detail::require(w >= 0, "mix", "weight of '" + name + "' is negative");
    for (const auto& c : components) c.validate();
  }
};

/// What a generated mixture turned out to be, per component and overall.
struct behaviour_stats {
  struct component {
    std::string spec;  ///< the component in `--mix` syntax
    double share = 0;  ///< its normalised weight
    index episodes = 0, successes = 0, steps = 0;
    double action_distance = 0;  ///< mean over steps and components of |a - reference(s)|
    double success_rate() const noexcept {
      return episodes ? static_cast<double>(successes) / static_cast<double>(episodes) : 0.0;
    }
  };
  std::vector<component> components;
  bool has_reference = false;
  double action_distance = 0;  ///< over all steps
};

/// A dataset and what made it.
template <Real Scalar>
struct behaviour_result {
  trajectory_dataset<Scalar> dataset;
  behaviour_stats stats;
};

/// Rolls out `opt.episodes` episodes of `task` and records them, with statistics per behaviour
/// component. Each step also records its component's index in the extra array "behaviour"
/// (1 x steps). Deterministic given `g`; the simple `mix` form draws exactly the random numbers
/// it always did (one per episode for the policy, the environment's, then noise per step).
/// `on_episode(e)` is called after each episode (progress reporting).
template <Real Scalar = double, class OnEpisode = void (*)(index)>
behaviour_result<Scalar> generate_behaviour(
    const task_info& task, any_environment& env, const behaviour_options& opt, rng& g,
    OnEpisode on_episode = [](index) {}) {
  static_assert(
      Real<Scalar>,
      "plare: generate_behaviour requirement failed: the storage type must be float or double");
  static_assert(std::is_invocable_v<OnEpisode&, index>,
                "plare: generate_behaviour requirement failed: `on_episode` must be callable as "
                "`on_episode(plare::index)`");
  opt.validate();
  const auto comps = opt.resolved();
  const index D = env.observation_dim(), A = env.action_dim(), T = env.max_episode_steps();
  for (const auto& c : comps) c.validate(A, D);
  auto find_policy = [&](const std::string& name) {
    auto it = task.policies.find(name);
    if (it == task.policies.end()) {
      std::string known;
      for (const auto& [k, v] : task.policies) {
        if (!known.empty()) known += ", ";
        known += k;
      }
      throw usage_error("policy", "task '" + task.name + "' has no scripted policy '" + name +
                                      "' (known: " + known + ")");
    }
    return it->second(env);
  };
  std::vector<scripted_policy> policies;
  std::vector<double> cum;
  double total = 0;
  for (const auto& c : comps) {
    policies.push_back(find_policy(c.policy));
    total += c.weight;
    cum.push_back(total);
  }
  detail::require(total > 0, "mix", "weights sum to zero");
  const bool has_ref = !opt.reference.empty() && task.policies.count(opt.reference) != 0;
  scripted_policy reference;
  if (has_ref) reference = find_policy(opt.reference);

  behaviour_stats stats;
  stats.has_reference = has_ref;
  for (const auto& c : comps) stats.components.push_back({c.spec(), c.weight / total});

  const index S = env.stateful() ? env.state_dim() : 0;
  const bool full = env.has_full_observation();
  behaviour_result<Scalar> out{trajectory_dataset<Scalar>(D, A, S, true), {}};
  auto& ds = out.dataset;
  ds.reserve_steps(opt.episodes * T);
  ds.task = task.name;

  matrix<double> obs(D, T), act(A, T), st(S, T), full_obs;
  vector<double> rew(T), a(A), ref_a(A), seen(D);
  std::vector<std::uint8_t> succ;
  std::vector<matrix<double>> full_chunks;
  std::vector<Scalar> which;
  which.reserve(static_cast<std::size_t>(opt.episodes * T));
  double dist_total = 0;
  index steps_total = 0;
  std::vector<double> offset(comps.size() ? static_cast<std::size_t>(D) : 0);
  for (index e = 0; e < opt.episodes; ++e) {
    const double pick = uniform01(g) * total;
    std::size_t k = 0;
    while (k + 1 < cum.size() && pick >= cum[k]) ++k;
    const auto& c = comps[k];
    auto& pol = policies[k];
    const double noise = c.noise >= 0 ? c.noise : opt.noise;
    const double eps = c.epsilon >= 0 ? c.epsilon : opt.epsilon;
    pol.reset();
    if (has_ref) reference.reset();
    env.reset(g);
    // the component's own draws come after the environment's, so the simple form is unchanged
    index stop_at = T + 1;
    if (c.stop_min >= 0)
      stop_at = c.stop_min +
                static_cast<index>(uniform01(g) * static_cast<double>(c.stop_max - c.stop_min + 1));
    std::fill(offset.begin(), offset.end(), 0.0);
    for (const auto& o : c.offsets)
      offset[static_cast<std::size_t>(o.dim)] += uniform(g, o.low, o.high);
    const bool offsets = !c.offsets.empty();
    const index stop_dims = c.stop_dims > 0 ? c.stop_dims : A;
    succ.clear();
    if (full) full_obs.resize(env.full_observation().size(), T);
    index t = 0;
    double dist = 0;
    bool ended = false;  // the environment said done (terminal, or its own horizon)
    for (; t < T; ++t) {
      obs.col(t) = env.observation();
      if (full) full_obs.col(t) = env.full_observation();
      if (S > 0) {
        const auto s = env.save_state();
        st.col(t) = Eigen::Map<const vector<double>>(s.data(), S);
      }
      if (eps > 0 && bernoulli(g, eps)) {
        for (index i = 0; i < A; ++i) a[i] = uniform(g, -1.0, 1.0);
      } else {
        if (offsets) {
          seen = env.observation();
          for (index i = 0; i < D; ++i) seen[i] += offset[static_cast<std::size_t>(i)];
          pol.act(seen, a);
        } else {
          pol.act(env.observation(), a);
        }
        if (t >= stop_at) a.head(stop_dims).setZero();
        if (noise > 0)
          for (index i = 0; i < A; ++i) a[i] += noise * normal(g);
      }
      a = a.cwiseMax(-1.0).cwiseMin(1.0);
      act.col(t) = a;
      if (has_ref) {
        reference.act(env.observation(), ref_a);
        // a scalar loop: GCC 12 with AVX-512 warns (falsely) on Eigen's packet path here
        double d = 0;
        for (index i = 0; i < A; ++i) d += std::abs(a[i] - std::clamp(ref_a[i], -1.0, 1.0));
        dist += d / static_cast<double>(A);
      }
      const step_result r = env.step(a);
      rew[t] = r.reward;
      succ.push_back(r.success ? 1 : 0);
      if (r.done) {
        ++t;
        ended = true;
        break;
      }
    }
    ds.add_episode(obs.leftCols(t), act.leftCols(t), rew.head(t), st.leftCols(t), succ);
    // terminal: done before the environment's horizon; done at it, or cut at T, is a timeout
    ds.end_episode(env.observation(), ended && t < env.max_episode_steps());
    which.insert(which.end(), static_cast<std::size_t>(t), static_cast<Scalar>(k));
    if (full) full_chunks.push_back(full_obs.leftCols(t));
    auto& cs = stats.components[k];
    ++cs.episodes;
    cs.successes += ds.episode_succeeded(ds.episode_count() - 1) ? 1 : 0;
    cs.steps += t;
    cs.action_distance += dist;
    dist_total += dist;
    steps_total += t;
    on_episode(e);
  }
  for (auto& cs : stats.components)
    cs.action_distance = cs.steps ? cs.action_distance / static_cast<double>(cs.steps) : 0.0;
  stats.action_distance = steps_total ? dist_total / static_cast<double>(steps_total) : 0.0;
  if (full) {
    matrix<Scalar> all(full_chunks.front().rows(), ds.step_count());
    index c = 0;
    for (const auto& m : full_chunks) {
      all.middleCols(c, m.cols()) = m.template cast<Scalar>();
      c += m.cols();
    }
    ds.extras()["observations_full"] = std::move(all);
  }
  ds.extras()["behaviour"] =
      Eigen::Map<const matrix<Scalar>>(which.data(), 1, static_cast<index>(which.size()));
  out.stats = std::move(stats);
  return out;
}

/// `generate_behaviour` without the statistics.
template <Real Scalar = double, class OnEpisode = void (*)(index)>
trajectory_dataset<Scalar> generate_dataset(
    const task_info& task, any_environment& env, const behaviour_options& opt, rng& g,
    OnEpisode on_episode = [](index) {}) {
  static_assert(
      Real<Scalar>,
      "plare: generate_dataset requirement failed: the storage type must be float or double");
  static_assert(std::is_invocable_v<OnEpisode&, index>,
                "plare: generate_dataset requirement failed: `on_episode` must be callable as "
                "`on_episode(plare::index)`");
  return generate_behaviour<Scalar>(task, env, opt, g, std::move(on_episode)).dataset;
}

PLARE_END_NAMESPACE

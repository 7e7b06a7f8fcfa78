// SPDX-License-Identifier: MIT
/// @file env/generate.hpp
/// @brief Behaviour-data generation: roll out a mix of scripted policies with action noise in
///        any environment and record a `trajectory_dataset`.
///
/// Recorded per step, aligned as in CPL's datasets (algorithm.md C.2): observation[t] is the
/// observation in which action[t] was taken, state[t] the simulator state before action[t],
/// reward[t] and success[t] follow action[t].
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

/// How behaviour episodes are made.
struct behaviour_options {
  index episodes = 100;
  /// Scripted policies (by the task's names) and their probabilities per episode.
  std::vector<std::pair<std::string, double>> mix{{"expert", 1.0}};
  double noise = 0.3;    ///< std of Gaussian noise added to each action component, then clipped
  double epsilon = 0.0;  ///< probability of a uniformly random action at a step
  void validate() const {
    detail::require(episodes > 0, "episodes", "must be positive, got " + std::to_string(episodes));
    detail::require(noise >= 0, "noise", "must be >= 0, got " + std::to_string(noise));
    detail::require(epsilon >= 0 && epsilon <= 1, "epsilon", "must be in [0, 1], got " + std::to_string(epsilon));
    detail::require(!mix.empty(), "mix", "needs at least one policy");
    for (const auto& [name, w] : mix)
      detail::require(w >= 0, "mix", "weight of '" + name + "' is negative");
  }
};

/// Rolls out `opt.episodes` episodes of `task` and records them. Deterministic given `g`.
/// `on_episode(e)` is called after each episode (progress reporting).
template <Real Scalar = double, class OnEpisode = void (*)(index)>
trajectory_dataset<Scalar> generate_dataset(const task_info& task, any_environment& env,
                                            const behaviour_options& opt, rng& g,
                                            OnEpisode on_episode = [](index) {}) {
  static_assert(Real<Scalar>, "plare: generate_dataset requirement failed: the storage type must be float or double");
  static_assert(std::is_invocable_v<OnEpisode&, index>,
                "plare: generate_dataset requirement failed: `on_episode` must be callable as `on_episode(plare::index)`");
  opt.validate();
  std::vector<scripted_policy> policies;
  std::vector<double> cum;
  double total = 0;
  for (const auto& [name, w] : opt.mix) {
    auto it = task.policies.find(name);
    if (it == task.policies.end()) {
      std::string known;
      for (const auto& [k, v] : task.policies) { if (!known.empty()) known += ", "; known += k; }
      throw usage_error("policy", "task '" + task.name + "' has no scripted policy '" + name + "' (known: " + known + ")");
    }
    policies.push_back(it->second(env));
    total += w;
    cum.push_back(total);
  }
  detail::require(total > 0, "mix", "weights sum to zero");

  const index D = env.observation_dim(), A = env.action_dim(), T = env.max_episode_steps();
  const index S = env.stateful() ? env.state_dim() : 0;
  const bool full = env.has_full_observation();
  trajectory_dataset<Scalar> ds(D, A, S, true);
  ds.reserve_steps(opt.episodes * T);
  ds.task = task.name;

  matrix<double> obs(D, T), act(A, T), st(S, T), full_obs;
  vector<double> rew(T), a(A);
  std::vector<std::uint8_t> succ;
  std::vector<matrix<double>> full_chunks;
  for (index e = 0; e < opt.episodes; ++e) {
    const double pick = uniform01(g) * total;
    std::size_t k = 0;
    while (k + 1 < cum.size() && pick >= cum[k]) ++k;
    auto& pol = policies[k];
    pol.reset();
    env.reset(g);
    succ.clear();
    if (full) full_obs.resize(env.full_observation().size(), T);
    index t = 0;
    for (; t < T; ++t) {
      obs.col(t) = env.observation();
      if (full) full_obs.col(t) = env.full_observation();
      if (S > 0) {
        const auto s = env.save_state();
        st.col(t) = Eigen::Map<const vector<double>>(s.data(), S);
      }
      if (opt.epsilon > 0 && bernoulli(g, opt.epsilon)) {
        for (index i = 0; i < A; ++i) a[i] = uniform(g, -1.0, 1.0);
      } else {
        pol.act(env.observation(), a);
        if (opt.noise > 0)
          for (index i = 0; i < A; ++i) a[i] += opt.noise * normal(g);
      }
      a = a.cwiseMax(-1.0).cwiseMin(1.0);
      act.col(t) = a;
      const step_result r = env.step(a);
      rew[t] = r.reward;
      succ.push_back(r.success ? 1 : 0);
      if (r.done) {
        ++t;
        break;
      }
    }
    ds.add_episode(obs.leftCols(t), act.leftCols(t), rew.head(t), st.leftCols(t), succ);
    if (full) full_chunks.push_back(full_obs.leftCols(t));
    on_episode(e);
  }
  if (full) {
    matrix<Scalar> all(full_chunks.front().rows(), ds.step_count());
    index c = 0;
    for (const auto& m : full_chunks) {
      all.middleCols(c, m.cols()) = m.template cast<Scalar>();
      c += m.cols();
    }
    ds.extras()["observations_full"] = std::move(all);
  }
  return ds;
}

PLARE_END_NAMESPACE

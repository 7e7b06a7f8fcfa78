// SPDX-License-Identifier: MIT
/// @file core/dataset.hpp
/// @brief The offline trajectory dataset: episodes of observations, actions, optional rewards,
///        per-step success and optional simulator states, stored contiguously.
///
/// Storage is one contiguous column-major block per field across all episodes (column = step),
/// so a segment is a zero-copy `Eigen::Map` and a training batch is gathered with one memcpy per
/// segment. On disk the same blocks are (steps, dim) C-order npy arrays: identical bytes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// Where an episode lies in the dataset's contiguous storage.
struct episode_span {
  index id = 0;
  index begin = 0;   ///< global step of the episode's first step
  index length = 0;  ///< number of steps
};

/// Episodes of (observation, action[, reward][, state]) steps, `Scalar` = float or double.
/// Simulator states are always double: exact replay and re-rendering need every bit.
///
/// Episode ends (issue 19, for IQL's transitions (s, a, r, s', terminal, timeout)): an episode
/// stores T observations, the ones actions were taken in, so the observation after its last
/// action is kept apart, one column per episode (`final_observations()`), with whether the
/// episode ended in a terminal state (`terminal(e)`; otherwise it was cut by its horizon, a
/// timeout). Both are optional as a whole (`has_episode_ends()`): datasets written before them
/// have neither, and then every episode counts as a timeout whose last step has no next
/// observation (`transitions` drops that step).
template <Real Scalar>
class trajectory_dataset {
 public:
  using scalar_type = Scalar;
  using const_map = Eigen::Map<const matrix<Scalar>>;
  using const_state_map = Eigen::Map<const matrix<double>>;

  trajectory_dataset() = default;
  /// @param observation_dim rows of each observation column
  /// @param action_dim rows of each action column
  /// @param state_dim rows of each simulator-state column (0: no states)
  /// @param has_rewards whether episodes carry per-step rewards
  trajectory_dataset(index observation_dim, index action_dim, index state_dim = 0,
                     bool has_rewards = true)
      : obs_dim_(observation_dim),
        act_dim_(action_dim),
        state_dim_(state_dim),
        has_rewards_(has_rewards) {
    detail::require(observation_dim > 0, "observation_dim",
                    "must be positive, got " + std::to_string(observation_dim));
    detail::require(action_dim > 0, "action_dim",
                    "must be positive, got " + std::to_string(action_dim));
    detail::require(state_dim >= 0, "state_dim", "must be >= 0, got " + std::to_string(state_dim));
  }

  index observation_dim() const noexcept { return obs_dim_; }
  index action_dim() const noexcept { return act_dim_; }
  index state_dim() const noexcept { return state_dim_; }
  bool has_rewards() const noexcept { return has_rewards_; }
  bool has_states() const noexcept { return state_dim_ > 0; }
  index episode_count() const noexcept { return static_cast<index>(offsets_.size()) - 1; }
  index step_count() const noexcept { return offsets_.back(); }

  void reserve_steps(index steps) {
    const auto n = static_cast<std::size_t>(steps);
    obs_.reserve(n * static_cast<std::size_t>(obs_dim_));
    act_.reserve(n * static_cast<std::size_t>(act_dim_));
    if (has_rewards_) rew_.reserve(n);
    if (state_dim_ > 0) states_.reserve(n * static_cast<std::size_t>(state_dim_));
    step_success_.reserve(n);
  }

  /// Appends one episode of T steps. `rewards` is ignored (may be empty) when the dataset has
  /// none; `states` must be state_dim x T when it has states; `step_success` has T entries.
  /// The episode succeeds if any step does (CPL's evaluation rule).
  template <class Obs, class Act, class Rew, class States>
  void add_episode(const Eigen::MatrixBase<Obs>& obs, const Eigen::MatrixBase<Act>& act,
                   const Eigen::MatrixBase<Rew>& rewards, const Eigen::MatrixBase<States>& states,
                   const std::vector<std::uint8_t>& step_success) {
    const index T = obs.cols();
    detail::require(T > 0, "episode", "an episode needs at least one step");
    detail::require(obs.rows() == obs_dim_, "observations", [&] {
      return "episode has " + std::to_string(obs.rows()) + " rows, dataset observation_dim is " +
             std::to_string(obs_dim_);
    });
    detail::require(act.rows() == act_dim_ && act.cols() == T, "actions", [&] {
      return "episode actions are " + std::to_string(act.rows()) + "x" +
             std::to_string(act.cols()) + ", expected " + std::to_string(act_dim_) + "x" +
             std::to_string(T);
    });
    detail::require(!has_rewards_ || rewards.size() == T, "rewards", [&] {
      return "episode has " + std::to_string(rewards.size()) + " rewards for " + std::to_string(T) +
             " steps";
    });
    detail::require(state_dim_ == 0 || (states.rows() == state_dim_ && states.cols() == T),
                    "states", [&] {
                      return "episode states are " + std::to_string(states.rows()) + "x" +
                             std::to_string(states.cols()) + ", expected " +
                             std::to_string(state_dim_) + "x" + std::to_string(T);
                    });
    detail::require(static_cast<index>(step_success.size()) == T, "success", [&] {
      return "episode has " + std::to_string(step_success.size()) + " success flags for " +
             std::to_string(T) + " steps";
    });
    append(obs_, obs);
    append(act_, act);
    if (has_rewards_) append(rew_, rewards);
    if (state_dim_ > 0) append(states_, states);
    bool any = false;
    for (auto s : step_success) {
      step_success_.push_back(s ? 1 : 0);
      any = any || s;
    }
    episode_success_.push_back(any ? 1 : 0);
    offsets_.push_back(offsets_.back() + T);
  }

  /// Records how the episode just added ended: the observation after its last action, and
  /// whether that state is terminal (false: the horizon cut it). Call it after every
  /// `add_episode` or never.
  template <class V>
  void end_episode(const Eigen::MatrixBase<V>& final_observation, bool terminal) {
    detail::require(final_obs_.size() == static_cast<std::size_t>((episode_count() - 1) * obs_dim_),
                    "episode_end",
                    "end_episode must follow add_episode, once per episode, for every episode");
    detail::require(final_observation.size() == obs_dim_, "final_observation", [&] {
      return "has " + std::to_string(final_observation.size()) +
             " entries, dataset observation_dim is " + std::to_string(obs_dim_);
    });
    for (index i = 0; i < obs_dim_; ++i)
      final_obs_.push_back(static_cast<Scalar>(final_observation(i)));
    terminal_.push_back(terminal ? 1 : 0);
  }
  /// Whether every episode has its final observation and terminal flag.
  bool has_episode_ends() const noexcept {
    return episode_count() > 0 && terminal_.size() == static_cast<std::size_t>(episode_count());
  }
  /// observation_dim x episode_count (0 columns without episode ends).
  const_map final_observations() const {
    return {final_obs_.data(), obs_dim_, has_episode_ends() ? episode_count() : 0};
  }
  /// Whether episode e ended in a terminal state (false without episode ends: a timeout).
  bool terminal(index e) const {
    check_episode(e);
    return has_episode_ends() && terminal_[static_cast<std::size_t>(e)] != 0;
  }
  const std::vector<std::uint8_t>& terminals() const noexcept { return terminal_; }

  episode_span episode(index e) const {
    check_episode(e);
    return {e, offsets_[static_cast<std::size_t>(e)],
            offsets_[static_cast<std::size_t>(e) + 1] - offsets_[static_cast<std::size_t>(e)]};
  }
  bool episode_succeeded(index e) const {
    check_episode(e);
    return episode_success_[static_cast<std::size_t>(e)] != 0;
  }

  /// All observations, observation_dim x step_count.
  const_map observations() const { return {obs_.data(), obs_dim_, step_count()}; }
  const_map actions() const { return {act_.data(), act_dim_, step_count()}; }
  /// Rewards as a 1 x step_count map (0 columns when the dataset has none).
  const_map rewards() const { return {rew_.data(), 1, has_rewards_ ? step_count() : 0}; }
  const_state_map states() const {
    return {states_.data(), state_dim_, has_states() ? step_count() : 0};
  }
  const std::vector<std::uint8_t>& step_success() const noexcept { return step_success_; }
  const std::vector<std::uint8_t>& episode_success() const noexcept { return episode_success_; }
  const std::vector<index>& episode_offsets() const noexcept { return offsets_; }

  /// Fraction of episodes that succeed at some step.
  double success_rate() const noexcept {
    if (episode_count() == 0) return 0.0;
    index n = 0;
    for (auto s : episode_success_) n += s;
    return static_cast<double>(n) / static_cast<double>(episode_count());
  }

  /// Named extra per-step arrays (rows x step_count), e.g. MetaWorld's full 39-dim observation
  /// beside the 35-dim policy input. Written and read with the dataset.
  std::map<std::string, matrix<Scalar>>& extras() noexcept { return extras_; }
  const std::map<std::string, matrix<Scalar>>& extras() const noexcept { return extras_; }

  /// Free-form description carried into the manifest: the task name and the generator settings
  /// (a JSON object as text, so the core stays free of a JSON dependency).
  std::string task;
  std::string generator_json = "{}";

  /// Raw storage, for the io component (read straight into it, write straight out of it).
  struct raw_storage {
    std::vector<Scalar>* observations;
    std::vector<Scalar>* actions;
    std::vector<Scalar>* rewards;
    std::vector<double>* states;
    std::vector<std::uint8_t>* step_success;
    std::vector<std::uint8_t>* episode_success;
    std::vector<index>* offsets;
    std::vector<Scalar>* final_observations;  ///< empty, or observation_dim x episodes
    std::vector<std::uint8_t>* terminals;     ///< empty, or one per episode
  };
  raw_storage raw() noexcept {
    return {&obs_,     &act_,       &rew_,     &states_, &step_success_, &episode_success_,
            &offsets_, &final_obs_, &terminal_};
  }

 private:
  template <class V, class M>
  static void append(std::vector<V>& dst, const Eigen::MatrixBase<M>& m) {
    const auto old = dst.size();
    dst.resize(old + static_cast<std::size_t>(m.size()));
    Eigen::Map<Eigen::Matrix<V, Eigen::Dynamic, Eigen::Dynamic>>(dst.data() + old, m.rows(),
                                                                 m.cols()) = m.template cast<V>();
  }
  void check_episode(index e) const {
    if (e < 0 || e >= episode_count())
      throw usage_error("episode", "index " + std::to_string(e) + " is out of range [0, " +
                                       std::to_string(episode_count()) + ")");
  }

  index obs_dim_ = 0, act_dim_ = 0, state_dim_ = 0;
  bool has_rewards_ = false;
  std::vector<Scalar> obs_, act_, rew_;
  std::vector<double> states_;
  std::vector<std::uint8_t> step_success_, episode_success_;
  std::vector<index> offsets_{0};
  std::vector<Scalar> final_obs_;
  std::vector<std::uint8_t> terminal_;
  std::map<std::string, matrix<Scalar>> extras_;
};

PLARE_END_NAMESPACE

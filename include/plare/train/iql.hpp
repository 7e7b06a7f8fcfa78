// SPDX-License-Identifier: MIT
/// @file train/iql.hpp
/// @brief The paper's reward-learning baselines (issue 19, algorithm.md B.3 and E): transitions
///        of a dataset, a Bradley-Terry reward model, and `iql_algorithm`, which is RL-VLM-F as
///        PLARE ran it (phase 0 trains the reward model on the preference labels, phase 1 runs
///        IQL on the labelled segments' transitions relabelled by it) or, without phase 0, IQL
///        on the dataset's true rewards.
///
/// IQL (Kostrikov et al.; PLARE's configs/rlvlmf.yaml), per update on a batch of B transitions
/// (s, a, r, s', d), all networks plain MLPs (Linear -> ReLU per hidden layer, a linear output):
/// 1. q^ = min(Q1'(s, a), Q2'(s, a)) from the target networks, v' = V(s');
/// 2. V: expectile regression onto q^ (tau 0.7), one Adam step;
/// 3. Q1, Q2: squared error to r + gamma (1 - d) v' (gamma 0.99), one Adam step each;
/// 4. the actor (the `mlp_policy`, with its dropout): AWR with weights min(exp((q^ - V(s)) / beta),
///    100), beta = 1/3, V(s) as before step 2, on CPL's surrogate log pi = -||mu(s) - a||^2;
/// 5. Q1', Q2' <- (1 - 0.005) Q' + 0.005 Q (Polyak).
/// The actor's rate comes from the trainer's schedule (`reward_then_cosine_schedule`: cosine
/// annealing over the IQL phase); the critics' and the reward model's Adam run at a constant
/// `critic_lr` (a choice: the reference sheet names one cosine schedule, the actor's).
/// Batches are D x B column-major matrices, gathered into buffers allocated once.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <numbers>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "plare/concepts/algorithm.hpp"
#include "plare/concepts/schedule.hpp"
#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/filter/label_filters.hpp"
#include "plare/loss/iql.hpp"
#include "plare/loss/likelihood.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/optim/adam.hpp"
#include "plare/train/batch.hpp"
#include "plare/train/step.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE

/// IQL's transitions (s, a, r, s', terminal, timeout) of a dataset, as indices into its storage.
/// Step t of an episode has s' = observation t + 1, or for its last step the episode's final
/// observation; without episode ends (datasets written before issue 19) the last step of every
/// episode has no s' and is left out. terminal: the last step of an episode that ended in a
/// terminal state (no bootstrap); timeout: the last step of one its horizon cut (bootstrapped
/// from its final observation).
template <Real S>
struct transition_set {
  std::vector<index> step;  ///< global step of (s, a, r)
  std::vector<index> next;  ///< global step of s', or -(e + 1): the final observation of episode e
  std::vector<std::uint8_t> terminal, timeout;
  std::vector<S> reward;           ///< the rewards training uses (true or relabelled)
  index dropped_without_next = 0;  ///< last steps left out (no final observation)

  index size() const noexcept { return static_cast<index>(step.size()); }
};

/// The transitions of the steps of `pairs`' segments (each step once, in dataset order), or of
/// the whole dataset when `pairs` is null. `reward` holds the dataset's rewards (zeros if it has
/// none: relabel them).
template <Real S>
transition_set<S> make_transitions(const trajectory_dataset<S>& ds,
                                   const std::vector<training_pair>* pairs) {
  std::vector<std::uint8_t> used(static_cast<std::size_t>(ds.step_count()), pairs ? 0 : 1);
  if (pairs)
    for (const auto& p : *pairs)
      for (const segment_ref* s : {&p.pair.first, &p.pair.second}) {
        const index b = ds.episode(s->episode).begin + s->start;
        for (index t = 0; t < s->length; ++t) used[static_cast<std::size_t>(b + t)] = 1;
      }
  transition_set<S> out;
  const bool ends = ds.has_episode_ends();
  for (index e = 0; e < ds.episode_count(); ++e) {
    const episode_span sp = ds.episode(e);
    for (index t = 0; t < sp.length; ++t) {
      const index g = sp.begin + t;
      if (!used[static_cast<std::size_t>(g)]) continue;
      const bool last = t + 1 == sp.length;
      if (last && !ends) {
        ++out.dropped_without_next;
        continue;
      }
      out.step.push_back(g);
      out.next.push_back(last ? -(e + 1) : g + 1);
      const bool term = last && ds.terminal(e);
      out.terminal.push_back(term ? 1 : 0);
      out.timeout.push_back(last && !term ? 1 : 0);
      out.reward.push_back(ds.has_rewards() ? ds.rewards()(0, g) : S(0));
    }
  }
  if (out.step.empty()) [[unlikely]]
    throw usage_error("transitions", "the segments hold no transition with a next observation (" +
                                         std::to_string(out.dropped_without_next) +
                                         " last steps without one)");
  return out;
}

/// A plain MLP critic: Linear -> ReLU hidden layers, a linear output, no dropout.
template <Real S>
mlp_policy<S> make_critic(index in, index out, const std::vector<index>& hidden, rng& g) {
  mlp_config c;
  c.observation_dim = in;
  c.action_dim = out;
  c.hidden = hidden;
  c.dropout = 0;
  c.linear_output = true;
  return mlp_policy<S>(c, g);
}

/// A network an algorithm owns beside the policy, with its optimizer (null: none, e.g. a
/// target network), for checkpoints.
template <Real S>
struct owned_network {
  std::string name;
  mlp_policy<S>* net = nullptr;
  adam<S>* opt = nullptr;
};

/// The reward model's shape and training.
struct reward_model_options {
  std::vector<index> hidden{512, 512};  ///< PLARE's RL-VLM-F: ContinuousMLPCritic [512, 512]
  index ensemble = 1;  ///< members (PLARE: 1; RL-VLM-F itself: 3), their mean is the reward
  double lr = 3e-4;

  void validate() const {
    if (!(ensemble > 0)) [[unlikely]]
      throw usage_error("reward_ensemble", "must be positive, got " + std::to_string(ensemble));
    if (hidden.empty()) [[unlikely]]
      throw usage_error("reward_hidden", "the list of hidden layer sizes is empty");
    for (index h : hidden)
      if (!(h > 0)) [[unlikely]]
        throw usage_error("reward_hidden",
                          "layer sizes must be positive, got " + std::to_string(h));
    if (!(std::isfinite(lr) && lr > 0)) [[unlikely]]
      throw usage_error("reward_lr", "must be positive, got " + std::to_string(lr));
  }
};

/// A state-action reward model r(s, a): an ensemble of MLPs on the column [s; a] (no output
/// squashing), trained with the Bradley-Terry loss on segment reward sums.
template <Real S>
class reward_model {
 public:
  reward_model(index obs_dim, index act_dim, reward_model_options o, rng& g)
      : o_(std::move(o)), d_(obs_dim), a_(act_dim) {
    o_.validate();
    for (index k = 0; k < o_.ensemble; ++k) {
      nets_.push_back(make_critic<S>(d_ + a_, 1, o_.hidden, g));
      opts_.emplace_back(adam_options{.learning_rate = o_.lr});
    }
  }
  index size() const noexcept { return static_cast<index>(nets_.size()); }
  const reward_model_options& options() const noexcept { return o_; }
  mlp_policy<S>& member(index k) noexcept { return nets_[static_cast<std::size_t>(k)]; }
  const mlp_policy<S>& member(index k) const noexcept { return nets_[static_cast<std::size_t>(k)]; }
  adam<S>& optimizer(index k) noexcept { return opts_[static_cast<std::size_t>(k)]; }

  /// One Bradley-Terry step of every member on the (D + A) x 2BL columns `sa` of a pair batch
  /// (segment-major: column k L + t is step t of segment k); returns the members' mean loss and
  /// the accuracy of their mean reward on the batch (before the step).
  bradley_terry_result train_step(const_matrix_ref<S> sa, index segment_length,
                                  std::span<const S> y, std::span<const S> w) {
    bradley_terry_result mean;
    const index l = segment_length, cols = sa.cols() / l;
    if (sum_r_.rows() != l || sum_r_.cols() != cols) sum_r_.setZero(l, cols);
    sum_r_.setZero();
    for (std::size_t k = 0; k < nets_.size(); ++k) {
      const matrix<S>& r = nets_[k].forward_train(sa, no_dropout_);
      const Eigen::Map<const matrix<S>> rl(r.data(), l, cols);
      sum_r_ += rl;
      const bradley_terry_result res = bradley_terry<S>(rl, y, w, d_r_);
      mean.loss += res.loss / static_cast<double>(nets_.size());
      if (grad_.size() != nets_[k].parameters().size()) grad_.resize(nets_[k].parameters().size());
      nets_[k].backward(Eigen::Map<const matrix<S>>(d_r_.data(), 1, sa.cols()), grad_);
      opts_[k].step(nets_[k].parameters(), std::span<const S>(grad_));
    }
    // the accuracy of the ensemble's mean reward (the reward IQL sees), before this step
    const bradley_terry_result acc = bradley_terry<S>(sum_r_, y, w, d_r_);
    mean.accuracy = acc.accuracy;
    mean.decided = acc.decided;
    return mean;
  }

  /// The mean over the members of r(s, a) for each column of `sa` into `out` (evaluation mode).
  void predict(const_matrix_ref<S> sa, std::span<S> out) const {
    detail::require_batch(out.size(), static_cast<std::size_t>(sa.cols()), "rewards");
    std::fill(out.begin(), out.end(), S(0));
    matrix<S> r(1, sa.cols());
    for (const auto& n : nets_) {
      n.act(sa, r);
      for (index c = 0; c < sa.cols(); ++c)
        out[static_cast<std::size_t>(c)] += r(0, c) / static_cast<S>(nets_.size());
    }
  }

 private:
  reward_model_options o_;
  index d_, a_;
  std::vector<mlp_policy<S>> nets_;
  std::vector<adam<S>> opts_;
  matrix<S> d_r_, sum_r_;
  std::vector<S> grad_;
  rng no_dropout_{0};  ///< never drawn from: the members have no dropout
};

/// Held-out accuracy of a reward model on labelled pairs: the share of the pairs with a
/// decided label (y != 0.5) whose segment with the larger predicted reward sum is the preferred.
template <Real S>
double reward_accuracy(const reward_model<S>& m, const trajectory_dataset<S>& ds,
                       const std::vector<training_pair>& pairs, index* decided = nullptr) {
  index n = 0, right = 0;
  matrix<S> sa;
  std::vector<S> r;
  auto sum = [&](const segment_ref& s) {
    const index b = ds.episode(s.episode).begin + s.start;
    sa.resize(ds.observation_dim() + ds.action_dim(), s.length);
    sa.topRows(ds.observation_dim()) = ds.observations().middleCols(b, s.length);
    sa.bottomRows(ds.action_dim()) = ds.actions().middleCols(b, s.length);
    clip_actions<S>(sa.bottomRows(ds.action_dim()));
    r.resize(static_cast<std::size_t>(s.length));
    m.predict(sa, r);
    double t = 0;
    for (S x : r) t += static_cast<double>(x);
    return t;
  };
  for (const auto& p : pairs) {
    if (p.y == 0.5) continue;
    ++n;
    right += (sum(p.pair.second) > sum(p.pair.first)) == (p.y > 0.5) ? 1 : 0;
  }
  if (decided) *decided = n;
  return n ? static_cast<double>(right) / static_cast<double>(n) : 0.0;
}

/// Phase 0 (the reward model) for `first_phase` updates at a constant rate, then cosine
/// annealing over the remaining updates (IQL's actor): a `Schedule`. With first_phase = 0 it is
/// `cosine_schedule` over `total`.
struct reward_then_cosine_schedule {
  using schedule_concept = schedule_tag;
  double lr = 3e-4;
  index first_phase = 0;
  index total = 1;

  double learning_rate(index k) const noexcept {
    if (k < first_phase) return lr;
    const index span = std::max<index>(1, total - first_phase);
    if (k - first_phase >= span) return 0.0;
    return lr * 0.5 *
           (1 + std::cos(std::numbers::pi * static_cast<double>(k - first_phase) /
                         static_cast<double>(span)));
  }
  index phase(index k) const noexcept { return k < first_phase ? 0 : 1; }
  bool restarts_after(index) const noexcept { return false; }
};
static_assert(Schedule<reward_then_cosine_schedule>);

/// IQL's options (PLARE's configs/rlvlmf.yaml).
struct iql_options {
  double expectile = 0.7;
  double beta = 1.0 / 3.0;  ///< AWR temperature: weights exp(adv / beta)
  double max_weight = 100;  ///< clip of exp(adv / beta)
  double polyak = 0.005;    ///< target-network rate tau
  double discount = 0.99;
  double critic_lr = 3e-4;  ///< Adam of V, Q1, Q2 (constant)
  std::vector<index> critic_hidden{512, 512};
  index batch = 96;  ///< transitions per IQL update
  /// IQL's reward is this times the transition's (true or relabelled). MetaWorld's rewards, and
  /// so the Sawyer tasks', lie in [0, 10]; CPL's IQL divided them by 10 (algorithm.md C): with
  /// gamma 0.99 the values then reach ~100, not ~1000, and the advantages AWR exponentiates at
  /// beta 1/3 shrink by the same factor.
  double reward_scale = 1;
  bool whole_dataset =
      false;            ///< IQL on every transition of the dataset, not only the labelled segments'
  bool relabel = true;  ///< rewards from the reward model (RL-VLM-F); false: the dataset's (IQL)

  void validate() const {
    auto bad = [](const char* o, const std::string& why) { throw usage_error(o, why); };
    if (!(expectile > 0 && expectile < 1))
      bad("expectile", "must lie in (0, 1), got " + std::to_string(expectile));
    if (!(beta > 0 && std::isfinite(beta)))
      bad("beta", "must be positive, got " + std::to_string(beta));
    if (!(max_weight > 0)) bad("max_weight", "must be positive, got " + std::to_string(max_weight));
    if (!(polyak > 0 && polyak <= 1))
      bad("polyak", "must lie in (0, 1], got " + std::to_string(polyak));
    if (!(discount > 0 && discount <= 1))
      bad("iql_discount", "must lie in (0, 1], got " + std::to_string(discount));
    if (!(std::isfinite(critic_lr) && critic_lr > 0))
      bad("critic_lr", "must be positive, got " + std::to_string(critic_lr));
    if (!(batch > 0)) bad("batch", "must be positive, got " + std::to_string(batch));
    if (!(std::isfinite(reward_scale) && reward_scale > 0))
      bad("reward_scale", "must be positive and finite, got " + std::to_string(reward_scale));
    for (index h : critic_hidden)
      if (!(h > 0)) bad("critic_hidden", "layer sizes must be positive");
    if (critic_hidden.empty()) bad("critic_hidden", "the list of hidden layer sizes is empty");
  }
};

/// RL-VLM-F (a reward-model phase 0, then IQL on relabelled transitions) or IQL on the dataset's
/// rewards (`relabel = false`: no phase 0 is expected). Owns the reward model, V, Q1, Q2 and the
/// target networks; the trainer owns the actor (`mlp_policy`) and its Adam.
template <Real S>
class iql_algorithm {
 public:
  using algorithm_concept = algorithm_tag;
  using scalar_type = S;

  /// `pairs`: the labelled pairs (the reward model's data, and whose segments IQL trains on).
  /// @throws usage_error for bad options, no transitions, or a batch larger than the data;
  ///         `relabel = false` on a dataset without rewards.
  iql_algorithm(const trajectory_dataset<S>& ds, std::vector<training_pair> pairs,
                index pair_batch_size, iql_options o, reward_model_options ro, std::uint64_t seed)
      : ds_(&ds),
        pairs_(std::make_unique<std::vector<training_pair>>(std::move(pairs))),
        o_((o.validate(), std::move(o))),
        reward_scale_(static_cast<S>(o_.reward_scale)),
        d_(ds.observation_dim()),
        a_(ds.action_dim()),
        init_(rng::stream(seed, 3)),
        rewards_(d_, a_, ro, init_),
        v_(make_critic<S>(d_, 1, o_.critic_hidden, init_)),
        q1_(make_critic<S>(d_ + a_, 1, o_.critic_hidden, init_)),
        q2_(make_critic<S>(d_ + a_, 1, o_.critic_hidden, init_)),
        q1t_(q1_),
        q2t_(q2_),
        v_opt_(adam_options{.learning_rate = o_.critic_lr}),
        q1_opt_(adam_options{.learning_rate = o_.critic_lr}),
        q2_opt_(adam_options{.learning_rate = o_.critic_lr}) {
    if (!o_.relabel && !ds.has_rewards()) [[unlikely]]
      throw usage_error(
          "algo", "IQL on the dataset's rewards needs a dataset with rewards (this one has none)");
    trans_ = make_transitions(ds, o_.whole_dataset ? nullptr : pairs_.get());
    if (!(o_.batch <= trans_.size())) [[unlikely]]
      throw usage_error("batch", std::to_string(o_.batch) +
                                     " transitions per batch is more than the " +
                                     std::to_string(trans_.size()) + " transitions");
    if (o_.relabel) {
      pair_batch_ = std::make_unique<pair_batch<S>>(ds, *pairs_, pair_batch_size);
      pair_sampler_ = epoch_sampler(static_cast<index>(pairs_->size()), pair_batch_size,
                                    seed ^ 0x5A3B1E5D0C9F7A21ull);
      pair_sa_.resize(d_ + a_, pair_batch_->obs.cols());
    }
    sampler_ = epoch_sampler(trans_.size(), o_.batch, seed ^ 0x1C3A5E7F9B2D4680ull);
    clipped_.resize(a_, ds.step_count());
    clipped_ = ds.actions();
    clip_actions<S>(clipped_);
    const index b = o_.batch;
    s_.resize(d_, b);
    s2_.resize(d_, b);
    sa_.resize(d_ + a_, b);
    act_.resize(a_, b);
    for (auto* v : {&r_, &done_, &qt_, &vn_, &v0_, &y_, &dv_, &dq_, &adv_, &w_, &logp_, &dlogp_})
      v->resize(static_cast<std::size_t>(b));
  }
  iql_algorithm(const iql_algorithm&) = delete;
  iql_algorithm(iql_algorithm&&) = default;

  template <class P, class O>
  step_stats update(P& policy, O& opt, const step_context& c) {
    step_stats st;
    st.step = c.step;
    st.lr = c.lr;
    if (c.phase == 0 && o_.relabel) {
      reward_step(st);
      if (c.next_phase != 0) relabel();  // the reward model is final: the IQL phase's rewards
    } else {
      if (o_.relabel && !relabelled_) relabel();  // no reward phase ran in this process
      iql_step(policy, opt, *c.dropout, st);
    }
    return st;
  }

  void save_state(trainer_state& s) const noexcept {
    s.sampler_epoch = pair_sampler_.epoch();
    s.sampler_cursor = pair_sampler_.cursor();
    s.extra_epoch = sampler_.epoch();
    s.extra_cursor = sampler_.cursor();
  }
  template <class P>
  void restore_state(const trainer_state& s, P&, const step_context&) {
    if (o_.relabel) pair_sampler_.restore(s.sampler_epoch, s.sampler_cursor);
    sampler_.restore(s.extra_epoch, s.extra_cursor);
    relabelled_ = false;  // the restored reward model relabels at the next IQL update
  }
  const char* phase_name(index phase) const noexcept {
    return phase == 0 && o_.relabel ? "reward" : "iql";
  }

  index segment_length() const noexcept { return pairs_->front().pair.first.length; }
  index pair_count() const noexcept { return static_cast<index>(pairs_->size()); }
  const transition_set<S>& transitions() const noexcept { return trans_; }
  const reward_model<S>& rewards() const noexcept { return rewards_; }
  const iql_options& options() const noexcept { return o_; }
  mlp_policy<S>& value() noexcept { return v_; }
  mlp_policy<S>& q(int k) noexcept { return k == 0 ? q1_ : q2_; }

  /// The networks beside the policy, for checkpoints (the reward model only when it is used).
  /// Const for the checkpoint writer, which only reads through the pointers.
  std::vector<owned_network<S>> networks() const {
    auto* self = const_cast<iql_algorithm*>(this);
    return self->networks_mutable();
  }

 private:
  std::vector<owned_network<S>> networks_mutable() {
    std::vector<owned_network<S>> n;
    if (o_.relabel)
      for (index k = 0; k < rewards_.size(); ++k)
        n.push_back({"reward_" + std::to_string(k), &rewards_.member(k), &rewards_.optimizer(k)});
    n.push_back({"value", &v_, &v_opt_});
    n.push_back({"q1", &q1_, &q1_opt_});
    n.push_back({"q2", &q2_, &q2_opt_});
    n.push_back({"q1_target", &q1t_, nullptr});
    n.push_back({"q2_target", &q2t_, nullptr});
    return n;
  }

 public:
  /// Recomputes the transitions' rewards with the reward model (evaluation mode, in chunks).
  void relabel() {
    const index n = trans_.size(), chunk = 4096;
    matrix<S> sa(d_ + a_, chunk);
    for (index first = 0; first < n; first += chunk) {
      const index m = std::min(chunk, n - first);
      for (index k = 0; k < m; ++k) {
        const index g = trans_.step[static_cast<std::size_t>(first + k)];
        sa.col(k).head(d_) = ds_->observations().col(g);
        sa.col(k).tail(a_) = clipped_.col(g);
      }
      rewards_.predict(sa.leftCols(m),
                       std::span<S>(trans_.reward.data() + first, static_cast<std::size_t>(m)));
    }
    relabelled_ = true;
  }

 private:
  void reward_step(step_stats& st) {
    pair_batch_->gather(pair_sampler_.next());
    pair_sa_.topRows(d_) = pair_batch_->obs;
    pair_sa_.bottomRows(a_) = pair_batch_->act;
    const bradley_terry_result r = rewards_.train_step(pair_sa_, pair_batch_->segment_length(),
                                                       pair_batch_->y, pair_batch_->w);
    st.loss = st.reward_loss = r.loss;
    st.accuracy = r.accuracy;
  }

  template <class P, class O>
  void iql_step(P& policy, O& opt, rng& dropout, step_stats& st) {
    const auto idx = sampler_.next();
    const index b = o_.batch;
    for (index k = 0; k < b; ++k) {
      const auto i = static_cast<std::size_t>(idx[static_cast<std::size_t>(k)]);
      const index g = trans_.step[i], nx = trans_.next[i];
      s_.col(k) = ds_->observations().col(g);
      act_.col(k) = clipped_.col(g);
      if (nx >= 0)
        s2_.col(k) = ds_->observations().col(nx);
      else
        s2_.col(k) = ds_->final_observations().col(-nx - 1);
      r_[static_cast<std::size_t>(k)] = reward_scale_ * trans_.reward[i];
      done_[static_cast<std::size_t>(k)] = trans_.terminal[i] ? S(1) : S(0);
    }
    sa_.topRows(d_) = s_;
    sa_.bottomRows(a_) = act_;
    // 1. targets
    {
      const matrix<S>& t1 = q1t_.forward_train(sa_, no_dropout_);
      for (index k = 0; k < b; ++k) qt_[static_cast<std::size_t>(k)] = t1(0, k);
      const matrix<S>& t2 = q2t_.forward_train(sa_, no_dropout_);
      for (index k = 0; k < b; ++k)
        qt_[static_cast<std::size_t>(k)] = std::min(qt_[static_cast<std::size_t>(k)], t2(0, k));
      const matrix<S>& vn = v_.forward_train(s2_, no_dropout_);
      for (index k = 0; k < b; ++k) vn_[static_cast<std::size_t>(k)] = vn(0, k);
    }
    // 2. V
    const matrix<S>& v = v_.forward_train(s_, no_dropout_);
    for (index k = 0; k < b; ++k) v0_[static_cast<std::size_t>(k)] = v(0, k);
    st.value_loss = expectile_loss<S>(qt_, v0_, o_.expectile, dv_);
    step_net(v_, v_opt_, dv_);
    // 3. Q1, Q2
    const S gamma = static_cast<S>(o_.discount);
    for (index k = 0; k < b; ++k) {
      const auto i = static_cast<std::size_t>(k);
      y_[i] = r_[i] + gamma * (S(1) - done_[i]) * vn_[i];
    }
    st.q_loss = 0;
    for (auto [q, qo] : {std::pair{&q1_, &q1_opt_}, std::pair{&q2_, &q2_opt_}}) {
      const matrix<S>& qv = q->forward_train(sa_, no_dropout_);
      st.q_loss +=
          squared_td_loss<S>(std::span<const S>(qv.data(), static_cast<std::size_t>(b)), y_, dq_);
      step_net(*q, *qo, dq_);
    }
    // 4. the actor: AWR
    double adv = 0;
    for (index k = 0; k < b; ++k) {
      const auto i = static_cast<std::size_t>(k);
      adv_[i] = qt_[i] - v0_[i];
      adv += static_cast<double>(adv_[i]);
    }
    st.advantage_mean = adv / static_cast<double>(b);
    st.weight_mean = awr_weights<S>(adv_, o_.beta, o_.max_weight, w_);
    const matrix<S>& mu = policy.forward_train(s_, dropout);
    Eigen::Map<matrix<S>> lp(logp_.data(), 1, b);
    squared_error_log_likelihood<S>(mu, act_, diff_, lp);
    st.loss = awr_loss<S>(logp_, w_, dlogp_);
    double bc = 0;
    for (S x : logp_) bc -= static_cast<double>(x);
    st.bc_loss = bc / static_cast<double>(b);
    squared_error_backward<S>(diff_, Eigen::Map<const matrix<S>>(dlogp_.data(), 1, b), d_mu_);
    const auto params = policy.parameters();
    if (grad_.size() != params.size()) grad_.resize(params.size());
    policy.backward(d_mu_, grad_);
    double g2 = 0;
    for (const S g : grad_) g2 += static_cast<double>(g) * static_cast<double>(g);
    st.grad_norm = std::sqrt(g2);
    opt.step(params, std::span<const S>(grad_));
    // 5. Polyak
    const S tau = static_cast<S>(o_.polyak);
    for (auto [t, q] : {std::pair{&q1t_, &q1_}, std::pair{&q2t_, &q2_}}) {
      auto tp = t->parameters();
      const auto qp = q->parameters();
      for (std::size_t i = 0; i < tp.size(); ++i) tp[i] = (S(1) - tau) * tp[i] + tau * qp[i];
    }
  }

  /// Backward of a 1-output critic's last forward pass with dloss/doutput `d`, one Adam step.
  void step_net(mlp_policy<S>& n, adam<S>& o, const std::vector<S>& d) {
    auto& g = critic_grad_;
    if (g.size() < n.parameters().size()) g.resize(n.parameters().size());
    std::span<S> gs(g.data(), n.parameters().size());
    n.backward(Eigen::Map<const matrix<S>>(d.data(), 1, static_cast<index>(d.size())), gs);
    o.step(n.parameters(), std::span<const S>(gs));
  }

  const trajectory_dataset<S>* ds_;
  std::unique_ptr<std::vector<training_pair>> pairs_;
  iql_options o_;
  S reward_scale_;
  index d_, a_;
  rng init_;
  reward_model<S> rewards_;
  mlp_policy<S> v_, q1_, q2_, q1t_, q2t_;
  adam<S> v_opt_, q1_opt_, q2_opt_;
  transition_set<S> trans_;
  bool relabelled_ = false;
  std::unique_ptr<pair_batch<S>> pair_batch_;
  epoch_sampler pair_sampler_, sampler_;
  matrix<S> pair_sa_, clipped_, s_, s2_, sa_, act_, diff_, d_mu_;
  std::vector<S> r_, done_, qt_, vn_, v0_, y_, dv_, dq_, adv_, w_, logp_, dlogp_, grad_,
      critic_grad_;
  rng no_dropout_{0};  ///< never drawn from: the critics have no dropout
};

/// The trainer of `algo = iql` and `algo = rlvlmf`: the `mlp_policy` actor with its Adam, the
/// algorithm's own networks, phase 0 (rlvlmf: `reward_steps` updates) then cosine annealing.
template <Real S>
using iql_trainer = basic_trainer<mlp_policy<S>, iql_algorithm<S>, adam<S>,
                                  reward_then_cosine_schedule, soft_equal>;

#if defined(PLARE_EXTERN_TEMPLATES)
// compiled once, in plare_instances (cmake/instances.cpp)
extern template class basic_trainer<mlp_policy<float>, iql_algorithm<float>, adam<float>,
                                    reward_then_cosine_schedule, soft_equal>;
extern template class basic_trainer<mlp_policy<double>, iql_algorithm<double>, adam<double>,
                                    reward_then_cosine_schedule, soft_equal>;
#endif

/// IQL's and the reward model's options from a `train_config`.
inline iql_options iql_options_of(const train_config& c) {
  iql_options o;
  o.expectile = c.expectile;
  o.beta = c.beta;
  o.polyak = c.polyak;
  o.discount = c.iql_discount;
  o.critic_lr = c.critic_lr;
  o.critic_hidden = c.critic_hidden;
  o.batch = c.iql_batch;
  o.reward_scale = c.reward_scale;
  o.whole_dataset = c.whole_dataset;
  o.relabel = c.algo == algorithm::rlvlmf;
  return o;
}
inline reward_model_options reward_options_of(const train_config& c) {
  return {.hidden = c.reward_hidden, .ensemble = c.reward_ensemble, .lr = c.critic_lr};
}
inline reward_then_cosine_schedule iql_schedule_of(const train_config& c) noexcept {
  return {c.lr, c.algo == algorithm::rlvlmf ? c.reward_steps : 0, c.steps};
}

/// An `iql_trainer` built from `c` (algo iql or rlvlmf) on `ds` and the labelled `pairs`.
/// @throws usage_error for a bad configuration.
template <Real S>
std::unique_ptr<iql_trainer<S>> make_iql_trainer(const train_config& c,
                                                 const trajectory_dataset<S>& ds,
                                                 std::vector<training_pair> pairs) {
  c.validate();
  if (!(c.algo == algorithm::iql || c.algo == algorithm::rlvlmf)) [[unlikely]]
    throw usage_error("algo",
                      std::string("iql_trainer runs iql or rlvlmf, not ") + to_string(c.algo));
  iql_algorithm<S> a(ds, std::move(pairs), c.batch, iql_options_of(c), reward_options_of(c),
                     c.seed);
  return std::make_unique<iql_trainer<S>>(
      c, make_policy<S>(ds, c), std::move(a),
      adam<S>(adam_options{.learning_rate = c.lr, .weight_decay = c.weight_decay}),
      iql_schedule_of(c));
}

PLARE_END_NAMESPACE

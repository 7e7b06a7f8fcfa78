// SPDX-License-Identifier: MIT
/// @file train/step.hpp
/// @brief What the trainer hands an algorithm for one update (`step_context`), what the update
///        reports (`step_stats`) and the resumable state beside the weights (`trainer_state`).
#pragma once

#include <cstdint>

#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// One update as the trainer sees it. The schedule has been asked already: the algorithm uses
/// `phase` and `lr` and never looks at a schedule itself, so any `Schedule` fits any `Algorithm`.
struct step_context {
  index step = 0;          ///< the update's index (0-based)
  index phase = 0;         ///< the schedule's phase of this update
  index next_phase = 0;    ///< the schedule's phase of the next update (a phase ends after this one
                           ///< when they differ)
  index phase_begin = 0;   ///< the first update of this phase (phases never go back)
  double lr = 0;           ///< learning rate of this update (already set on the optimizer)
  rng* dropout = nullptr;  ///< the training's dropout stream (state saved in checkpoints)
};

/// What one update did.
struct step_stats {
  index step = 0;         ///< the step just run (0-based)
  bool bc_phase = false;  ///< BC-only update
  double loss = 0;        ///< the optimised loss
  double cpl_loss = 0;    ///< 0 in the BC phase (CPL logs it so)
  double bc_loss = 0;
  double accuracy = 0;  ///< preference accuracy of the batch, CPL's definition
  double lr = 0;        ///< learning rate of this update
  // the loss's regime on this batch (cpl_batch_stats; also computed in the BC phase)
  double score_mean = 0;  ///< mean segment score A = alpha sum_t gamma^t log pi
  double score_std = 0;   ///< spread of A over the batch's segments
  double logit_mean = 0;  ///< mean biased logit of the targets
  double saturated = 0;   ///< share of pairs with |logit| > cpl_saturation_logit
  double grad_norm = 0;   ///< Euclidean norm of the gradient of the optimised loss
  double alpha = 0;       ///< the alpha of this step's scores
  index phase = 0;        ///< the schedule's phase of this update (set by the trainer)
  // the baselines (issue 19): reward-model and IQL losses (0 where they do not apply)
  double reward_loss = 0;     ///< Bradley-Terry loss of the reward model
  double value_loss = 0;      ///< IQL's expectile loss of V
  double q_loss = 0;          ///< sum of the two Q functions' squared TD errors
  double advantage_mean = 0;  ///< mean of Q^(s, a) - V(s) over the batch
  double weight_mean = 0;     ///< mean AWR weight min(exp(adv / beta), 100)
};

/// The mutable state beside weights and moments, for checkpoints. The trainer fills `step` and
/// `dropout_rng`; the algorithm the rest (`Algorithm::save_state`).
struct trainer_state {
  index step = 0;  ///< next step to run
  rng::state_type dropout_rng{};
  std::int64_t sampler_epoch = 0;
  index sampler_cursor = 0;
  double alpha = 0;              ///< the alpha in use (chosen once with alpha_target > 0)
  std::int64_t extra_epoch = 0;  ///< a second sampler's position (IQL's transitions)
  index extra_cursor = 0;
};

PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file fwd.hpp
/// @brief Forward declarations of plare::core's main public types and templates, for headers
///        that only name them (a pointer, a reference, a function's declaration) and should not
///        pay for Eigen: this header includes `<concepts>` and plare/config.hpp only. The
///        templates' default arguments are given here, once (the defining headers include this
///        one), so `plare::trainer<float>` means the same with or without the full headers.
#pragma once

#include <concepts>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

/// The scalar types plare supports (exactly two, so templates never multiply).
template <class T>
concept Real = std::same_as<T, float> || std::same_as<T, double>;

// errors (core/error.hpp)
class error;
class usage_error;
class data_error;
class internal_error;

// data (core/)
class rng;
struct segment_ref;
struct pair_ref;
struct label;
struct teacher_result;
struct preference_record;
struct label_counts;
struct preference_dataset;
struct rgb_image;
template <Real Scalar>
class trajectory_dataset;
template <Real Scalar>
class segment_view;
template <Real Scalar>
class rendered_segment;  // label/frames.hpp

// environments and teachers (env/, teacher/)
struct task_info;
class any_environment;
class point_mass_env;
template <class Score>
class oracle_teacher;
template <class Inner>
class noisy_teacher;

// label filters, losses, schedules, optimizers, networks (filter/, loss/, train/, optim/, nn/)
struct ignore_equal;
struct drop_equal;
struct soft_equal;
struct cpl_options;
class cpl_loss;
struct constant_schedule;
struct two_phase_schedule;
struct cosine_schedule;
template <Real S>
class adam;
template <Real S>
class sgd;
template <Real Scalar>
class mlp_policy;

// training and evaluation (train/, eval/)
struct train_config;
struct evaluation_result;
template <Real S>
class bc_algorithm;
template <Real S, class Loss = cpl_loss>
class cpl_algorithm;
template <Real S, class Loss = cpl_loss>
class configured_algorithm;
template <class Policy, class Algorithm, class Optimizer, class Schedule = two_phase_schedule,
          class Filter = ignore_equal>
class basic_trainer;

/// The trainer the program uses: an `mlp_policy<S>`, BC or CPL (with `Loss`) as `cfg.algo` says,
/// `Optimizer`, CPL's two-phase schedule from the config. `trainer<float>(cfg, ds, pairs)`
/// (train/trainer.hpp).
template <Real S, class Loss = cpl_loss, class Optimizer = adam<S>>
using trainer = basic_trainer<mlp_policy<S>, configured_algorithm<S, Loss>, Optimizer,
                              two_phase_schedule, ignore_equal>;

PLARE_END_NAMESPACE

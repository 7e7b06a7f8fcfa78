// SPDX-License-Identifier: MIT
/// @file io/experiment.hpp
/// @brief Compile-time configured experiments: `experiment<Policy, Loss, Filter, Teacher,
///        FrameSelector>` names every component of a PLARE run as a type, so a controller
///        embedding plare pays for no virtual call and a wrong combination does not compile.
///
/// The program chooses the same components by name at run time (the registries); an
/// experiment's types are what those names resolve to, and the same seeds give the same labels
/// and weights either way (tests/learn/experiment_test.cpp checks it).
///
/// @code
/// using my_run = plare::io::experiment<plare::mlp_policy<float>, plare::cpl_loss,
/// plare::ignore_equal,
///                                  my_teacher, plare::first_middle_last>;
/// my_run run{.teacher = t};
/// auto labels = run.label(ds_double, sampler, {.store = "run.labels", .pairs = 2000, .seed = 2});
/// auto tr = run.make_trainer(cfg, ds_float, labels.preferences);
/// tr->run();
/// @endcode
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/experiment.hpp needs the plare::io CMake target (nlohmann-json)"
#endif

#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "plare/concepts/frame_selector.hpp"
#include "plare/concepts/label_filter.hpp"
#include "plare/concepts/loss.hpp"
#include "plare/concepts/policy.hpp"
#include "plare/concepts/teacher.hpp"
#include "plare/filter/label_filters.hpp"
#include "plare/io/label_run.hpp"
#include "plare/select/frames.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The "teacher" of an experiment on unlabelled data: no labels, so the run is BC on the
/// sampled segments and the filter must be `no_filter`.
struct no_teacher {};

/// The filter of an experiment without labels (keeps every pair at weight 1, target 0.5).
struct no_filter {
  using label_filter_concept = label_filter_tag;
  bool keep(label) const noexcept { return true; }
  double weight(label) const noexcept { return 1.0; }
  double target(label) const noexcept { return 0.5; }
  std::string name() const { return "none"; }
};

namespace detail {
template <class Policy>
struct experiment_scalar {
  using type = float;
};
template <class Policy>
requires requires { typename Policy::scalar_type; }
struct experiment_scalar<Policy> {
  using type = typename Policy::scalar_type;
};
}  // namespace detail

/// One PLARE run as types (P: the policy, L: the loss, F: the filter, T: the teacher, FS: the
/// frame selector): `Teacher` labels pairs of segments shown as the frames
/// `FrameSelector` picks (a VLM teacher; other teachers see the whole segment), `Filter` makes
/// the training pairs, and `Loss` (a `PreferenceLoss`) trains `Policy` with CPL's schedule and
/// Adam. `Teacher = no_teacher` gives BC on unlabelled data. `make_trainer` builds the policy as
/// `plare train` does, so P is an `mlp_policy<S>` there; `basic_trainer` takes any other.
template <class P, class L, class F, class T, class FS>
struct experiment {
  using scalar_type = typename detail::experiment_scalar<P>::type;
  using policy_type = P;
  using loss_type = L;
  using filter_type = F;
  using teacher_type = T;
  using frame_selector_type = FS;
  static constexpr bool labelled = !std::same_as<T, no_teacher>;

  // one line each, at the experiment's name, for the combinations that cannot work
  static_assert(plare::Policy<P> && DifferentiablePolicy<P>,
                "plare::io::experiment: Policy must model DifferentiablePolicy (e.g. "
                "plare::mlp_policy<float>)");
  static_assert(
      PreferenceLoss<L, scalar_type>,
      "plare::io::experiment: Loss must model PreferenceLoss<Loss, scalar> (e.g. plare::cpl_loss)");
  static_assert(LabelFilter<F>,
                "plare::io::experiment: Filter must model LabelFilter (e.g. plare::ignore_equal)");
  static_assert(
      labelled || std::same_as<F, no_filter>,
      "plare::io::experiment: a label filter needs labels, but Teacher is plare::io::no_teacher: "
      "use plare::io::no_filter");
  static_assert(!labelled || plare::Teacher<T, segment_view<double>> ||
                    plare::Teacher<T, rendered_segment<double>>,
                "plare::io::experiment: Teacher must model Teacher over segment_view<double> or "
                "rendered_segment<double>");
  static_assert(plare::FrameSelector<FS>,
                "plare::io::experiment: FrameSelector must model FrameSelector (e.g. "
                "plare::first_middle_last)");

  using algorithm_type =
      std::conditional_t<labelled, cpl_algorithm<scalar_type, L>, bc_algorithm<scalar_type>>;
  using trainer_type = basic_trainer<P, algorithm_type, adam<scalar_type>, two_phase_schedule, F>;

  T teacher{};
  FS frames{};
  F filter{};
  L loss{};

  /// Labels the pairs of `sampler` into the label store `opt.store` (resumable, as `plare label`).
  template <class Sampler>
  label_run_result label(const trajectory_dataset<double>& ds, const Sampler& sampler,
                         const label_run_options& opt,
                         const label_run_callbacks& cb = {}) requires labelled {
    return run_labelling(ds, sampler, frames, teacher, opt, cb);
  }

  /// The training pairs `filter` keeps of `prefs`.
  std::vector<training_pair> training_pairs(const preference_dataset& prefs) const {
    return make_training_pairs(prefs, filter);
  }

  /// The trainer for `cfg` on `prefs`'s pairs of `ds` (the policy from `cfg`'s shape and seed, as
  /// `plare train` makes it). `cfg.algo` must be CPL for a labelled experiment.
  std::unique_ptr<trainer_type> make_trainer(train_config cfg,
                                             const trajectory_dataset<scalar_type>& ds,
                                             const preference_dataset& prefs) const {
    return make_trainer(std::move(cfg), ds, training_pairs(prefs));
  }
  std::unique_ptr<trainer_type> make_trainer(train_config cfg,
                                             const trajectory_dataset<scalar_type>& ds,
                                             std::vector<training_pair> pairs) const {
    cfg.validate();
    if (labelled && cfg.algo != algorithm::cpl) [[unlikely]]
      throw usage_error(
          "algo", "a labelled experiment trains CPL; use Teacher = plare::io::no_teacher for BC");
    if (!labelled) cfg.algo = algorithm::bc;
    P policy = make_policy<scalar_type>(ds, cfg);
    auto sched = make_schedule(cfg);
    adam<scalar_type> opt(adam_options{.learning_rate = cfg.lr, .weight_decay = cfg.weight_decay});
    if constexpr (labelled) {
      algorithm_type algo(ds, std::move(pairs), pair_options(cfg), loss, cpl_options_of(cfg));
      return std::make_unique<trainer_type>(std::move(cfg), std::move(policy), std::move(algo),
                                            std::move(opt), sched);
    } else {
      algorithm_type algo(ds, std::move(pairs), pair_options(cfg));
      return std::make_unique<trainer_type>(std::move(cfg), std::move(policy), std::move(algo),
                                            std::move(opt), sched);
    }
  }
};

}  // namespace io
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
// Wrong combinations of an experiment's parts, and a trainer's schedule and algorithm missing a
// requirement: each fails to compile with one sentence (issue 16). Built with
// PLARE_SHOULD_COMPILE every part is right and the program compiles.
#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>
#include <plare/io/experiment.hpp>

using teacher = plare::noisy_teacher<plare::oracle_teacher<plare::partial_return>>;

/// A loss with the right signature that does not opt in to PreferenceLoss.
struct untagged_loss {
#ifdef PLARE_SHOULD_COMPILE
  using preference_loss_concept = plare::preference_loss_tag;
#endif
  float value_and_gradient(plare::const_matrix_ref<float>, std::span<const float>,
                           std::span<const float>, plare::matrix_ref<float>) const {
    return 0;
  }
};
using loss_misuse = plare::io::experiment<plare::mlp_policy<float>, untagged_loss,
                                          plare::ignore_equal, teacher, plare::first_middle_last>;
static_assert(sizeof(loss_misuse) > 0);

// a label filter on an experiment without labels
#ifdef PLARE_SHOULD_COMPILE
using filter_misuse =
    plare::io::experiment<plare::mlp_policy<float>, plare::cpl_loss, plare::io::no_filter,
                          plare::io::no_teacher, plare::first_middle_last>;
#else
using filter_misuse =
    plare::io::experiment<plare::mlp_policy<float>, plare::cpl_loss, plare::ignore_equal,
                          plare::io::no_teacher, plare::first_middle_last>;
#endif
static_assert(sizeof(filter_misuse) > 0);

/// A schedule without phases.
struct rate_only {
  using schedule_concept = plare::schedule_tag;
  double learning_rate(plare::index) const { return 1e-3; }
#ifdef PLARE_SHOULD_COMPILE
  plare::index phase(plare::index) const { return 0; }
  bool restarts_after(plare::index) const { return false; }
#endif
};
static_assert(plare::check_schedule<rate_only>());

/// An algorithm that cannot be checkpointed.
struct stateless_algorithm {
  using algorithm_concept = plare::algorithm_tag;
  template <class P, class O>
  plare::step_stats update(P&, O&, const plare::step_context&) {
    return {};
  }
#ifdef PLARE_SHOULD_COMPILE
  void save_state(plare::trainer_state&) const {}
  template <class P>
  void restore_state(const plare::trainer_state&, P&, const plare::step_context&) {}
  const char* phase_name(plare::index) const { return "x"; }
#endif
};
static_assert(
    plare::check_algorithm<stateless_algorithm, plare::mlp_policy<float>, plare::adam<float>>());

int main() { return 0; }

// SPDX-License-Identifier: MIT
// Every public entry point checks its user types first: a type that misses one requirement gets
// the concept's one-line sentence saying what to add, not "no matching function" and a note
// tree. Each type below lacks one member unless PLARE_SHOULD_COMPILE is defined; the
// CMake test builds this file once without it and looks for every sentence.
#include <plare/env/point_mass.hpp>
#include <plare/eval/evaluate.hpp>
#include <plare/filter/label_filters.hpp>
#include <plare/io/label_run.hpp>
#include <plare/train/trainer.hpp>

#ifdef PLARE_SHOULD_COMPILE
#define PLARE_MISSING(...) __VA_ARGS__
#else
#define PLARE_MISSING(...)
#endif

namespace {
using seg = plare::segment_view<double>;

struct my_teacher {  // run_labelling
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "mine"; }
  PLARE_MISSING(plare::teacher_result label(const seg&, const seg&, plare::rng&) {
    return plare::teacher_result::success(plare::label::first());
  })
};
struct my_sampler {  // run_labelling
  PLARE_MISSING(using pair_sampler_concept = plare::pair_sampler_tag;)
  std::string name() const { return "first"; }
  plare::pair_ref pair(const plare::trajectory_dataset<double>&, plare::index) const {
    return {{0, 0, 2}, {0, 1, 2}};
  }
};
struct my_frames {  // run_labelling
  using frame_selector_concept = plare::frame_selector_tag;
  PLARE_MISSING(std::vector<plare::index> select(plare::index) const { return {0}; })
  std::string name() const { return "first"; }
};
struct my_filter {  // make_training_pairs
  using label_filter_concept = plare::label_filter_tag;
  PLARE_MISSING(bool keep(plare::label) const { return true; })
  double weight(plare::label) const { return 1; }
  double target(plare::label l) const { return l.y(); }
  std::string name() const { return "all"; }
};
struct my_loss {  // trainer
  PLARE_MISSING(using preference_loss_concept = plare::preference_loss_tag;)
  float value_and_gradient(plare::const_matrix_ref<float>, std::span<const float>,
                           std::span<const float>, plare::matrix_ref<float> d) const {
    d.setZero();
    return 0;
  }
};
struct my_optimizer {  // trainer
  using optimizer_concept = plare::optimizer_tag;
  void step(std::span<float>, std::span<const float>) {}
  PLARE_MISSING(void reset(){})
  void set_learning_rate(double) {}
};
struct my_policy {  // evaluate_policy
  using policy_concept = plare::policy_tag;
  using scalar_type = double;
  plare::index observation_dim() const { return 4; }
  plare::index action_dim() const { return 2; }
  PLARE_MISSING(void act(plare::const_matrix_ref<double>, plare::matrix_ref<double> out)
                    const { out.setZero(); })
};
struct my_env {  // evaluate_policy
  using environment_concept = plare::environment_tag;
  plare::vector<double> obs = plare::vector<double>::Zero(4);
  plare::index observation_dim() const { return 4; }
  plare::index action_dim() const { return 2; }
  plare::index max_episode_steps() const { return 3; }
  const plare::vector<double>& reset(plare::rng&) { return obs; }
  const plare::vector<double>& observation() const { return obs; }
  PLARE_MISSING(plare::step_result step(plare::const_vector_ref<double>) { return {}; })
};
}  // namespace

int main(int argc, char**) {
  if (argc < 100) return 0;  // compiled, never run: what is tested is the instantiation
  plare::trajectory_dataset<double> ds(4, 2);
  my_teacher teacher;
  plare::io::label_run_options opt;
  plare::io::run_labelling(ds, my_sampler{}, my_frames{}, teacher, opt);

  const plare::preference_dataset prefs;
  auto pairs = plare::make_training_pairs(prefs, my_filter{});

  const plare::trajectory_dataset<float> dsf(4, 2);
  plare::trainer<float, my_loss, my_optimizer> t(plare::train_config{}, dsf, pairs, my_loss{},
                                                 my_optimizer{});

  my_env env;
  return static_cast<int>(plare::evaluate_policy(my_policy{}, env, 1, 0).success_rate);
}

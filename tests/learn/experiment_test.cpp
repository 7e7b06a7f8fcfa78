// SPDX-License-Identifier: MIT
// The generic trainer and compile-time experiments (issue 16): an experiment's types are what
// the program's run-time names resolve to, and both give the same labels and the same weights;
// the generic trainer runs SGD with a cosine schedule; the program's trainer is the generic one
// with CPL's parts, bit for bit.
#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>
#include <plare/env/point_mass.hpp>
#include <plare/filter/registry.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/loss/registry.hpp>
#include <plare/optim/registry.hpp>
#include <plare/optim/sgd.hpp>
#include <plare/select/registry.hpp>
#include <plare/io/teacher_registry.hpp>
#include <plare/io/experiment.hpp>
#include <unistd.h>

#include "learn_test_util.hpp"

namespace fs = std::filesystem;

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace experiment_test {
namespace {
using noisy_return = plare::noisy_teacher<plare::oracle_teacher<plare::partial_return>>;
using pm_experiment =
    plare::io::experiment<plare::mlp_policy<float>, plare::cpl_loss, plare::ignore_equal,
                          noisy_return, plare::first_middle_last>;

struct temp_dir {
  fs::path path;
  temp_dir()
      : path(fs::temp_directory_path() / ("plare_experiment_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~temp_dir() { fs::remove_all(path); }
};

plare::train_config small_config() {
  plare::train_config c;
  c.hidden = {16, 16};
  c.dropout = 0.1;
  c.batch = 8;
  c.steps = 40;
  c.bc_steps = 10;
  c.warmup_steps = 5;
  c.lr = 1e-3;
  c.seed = 3;
  return c;
}

plare::io::label_run_options run_options(const fs::path& store) {
  plare::io::label_run_options o;
  o.store = store;
  o.pairs = 120;
  o.seed = 9;
  return o;
}

bool same_weights(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}
}  // namespace

TEST_CASE(
    "experiment: the program's run-time names resolve to the experiment's types, labels and "
    "weights") {
  temp_dir tmp;
  // the program generates in double, labels the double data and trains on the same files as float
  const auto ds_d = plare_test::point_mass_data<double>(40, 7);
  plare::io::save_dataset(tmp.path / "data", ds_d);
  const auto ds_f = plare::io::load_dataset<float>(tmp.path / "data");
  const plare::uniform_pair_sampler sampler{.segment_length = 10, .seed = 5};
  const plare::noise_model noise{.equal_threshold = 0.5, .flip = 0.2};

  // compile time: every part a type
  pm_experiment e{.teacher = noisy_return(plare::oracle_teacher<plare::partial_return>({}), noise)};
  const auto la = e.label(ds_d, sampler, run_options(tmp.path / "a.labels"));
  auto ta = e.make_trainer(small_config(), ds_f, la.preferences);
  ta->run();

  // run time: the registries, by the names `plare label` and `plare train` take
  plare::task_registry tasks;
  plare::register_point_mass(tasks);
  nlohmann::json settings;
  const plare::io::teacher_context ctx{ds_d, 10, 9, tasks, settings};
  auto teacher = plare::io::builtin_teachers().make(
      "noisy", {{"score", std::string("return")}, {"equal-threshold", 0.5}, {"flip", 0.2}}, ctx);
  const auto frames = plare::builtin_frame_selectors().make("first-middle-last", {});
  const auto filter = plare::builtin_label_filters().make("ignore-equal", {});
  const plare::train_config c = small_config();
  const auto loss = plare::builtin_preference_losses<float>().make(
      "cpl",
      {{"alpha", c.cpl.alpha}, {"bias", c.cpl.contrastive_bias}, {"discount", c.cpl.discount}});
  // the same types (the registered teacher scores through a type-erased callable)
  CHECK(teacher.target<plare::noisy_teacher<plare::oracle_teacher<plare::io::any_score>>>() !=
        nullptr);
  CHECK(frames.target<pm_experiment::frame_selector_type>() != nullptr);
  CHECK(filter.target<pm_experiment::filter_type>() != nullptr);
  CHECK(loss.target<pm_experiment::loss_type>() != nullptr);
  CHECK(filter.target<plare::drop_equal>() == nullptr);  // and target<> can say no
  REQUIRE(teacher.target<plare::noisy_teacher<plare::oracle_teacher<plare::io::any_score>>>()
              ->model()
              .flip == 0.2);

  const auto lb =
      plare::io::run_labelling(ds_d, sampler, frames, teacher, run_options(tmp.path / "b.labels"));
  REQUIRE(la.preferences.records.size() == lb.preferences.records.size());
  int equal_labels = 0, firsts = 0;
  for (std::size_t k = 0; k < la.preferences.records.size(); ++k) {
    CAPTURE(k);
    CHECK(la.preferences.records[k].value == lb.preferences.records[k].value);
    equal_labels += la.preferences.records[k].value.is_equal();
    firsts += la.preferences.records[k].value == plare::label::first();
  }
  CHECK(equal_labels > 0);  // the filter has something to do
  CHECK(firsts > 0);

  plare::trainer<float, plare::any_preference_loss<float>> tb(
      c, ds_f, plare::make_training_pairs(lb.preferences, filter), loss,
      plare::adam<float>(plare::adam_options{.learning_rate = c.lr}));
  tb.run();
  CHECK(same_weights(ta->policy().parameters(), tb.policy().parameters()));

  // and the program's own trainer type, the generic one with CPL's parts
  plare::trainer<float> tp(c, ds_f, la.preferences, plare::ignore_equal{});
  tp.run();
  CHECK(same_weights(ta->policy().parameters(), tp.policy().parameters()));
  CHECK(tp.algorithm().target<plare::cpl_algorithm<float>>() != nullptr);
}

TEST_CASE("basic_trainer: SGD with a cosine schedule through the concepts") {
  const auto ds = plare_test::point_mass_data<float>(30, 1);
  auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 60, 8, 2), plare::ignore_equal{});
  plare::train_config c = small_config();
  c.steps = 60;
  const plare::cosine_schedule sched{.lr = 0.05, .total = c.steps};
  CHECK(sched.learning_rate(0) == doctest::Approx(0.05));
  CHECK(sched.learning_rate(30) == doctest::Approx(0.025));
  CHECK(sched.learning_rate(60) == doctest::Approx(0.0));
  using bc_sgd = plare::basic_trainer<plare::mlp_policy<float>, plare::bc_algorithm<float>,
                                      plare::sgd<float>, plare::cosine_schedule>;
  bc_sgd t(c, plare::make_policy<float>(ds, c),
           plare::bc_algorithm<float>(ds, pairs, plare::pair_options(c)),
           plare::sgd<float>(plare::sgd_options{.momentum = 0.9}), sched);
  double first = 0, last = 0;
  struct recorder {
    double* first;
    double* last;
    void on_step(const plare::step_stats& st) {
      if (st.step < 5) *first += st.loss / 5;  // means over the first and the last five updates
      if (st.step >= 55) *last += st.loss / 5;
    }
  } rec{&first, &last};
  const std::vector<float> before(t.policy().parameters().begin(), t.policy().parameters().end());
  CHECK(t.run(rec) == 60);
  CHECK(std::string(t.phase()) == "bc");
  CHECK(t.optimizer().learning_rate() ==
        doctest::Approx(sched.learning_rate(59)));  // the schedule reached SGD
  CHECK(last < 0.85 * first);                       // BC's NLL falls
  CHECK(!same_weights(before, t.policy().parameters()));
}

TEST_CASE(
    "two_phase_schedule is CPL's: BC phase, restart, linear warm-up; with no BC phase no warm-up") {
  const plare::two_phase_schedule s{.lr = 1e-3, .first_phase = 10, .warmup = 20};
  CHECK(s.phase(9) == 0);
  CHECK(s.phase(10) == 1);
  CHECK(s.restarts_after(9));
  CHECK(!s.restarts_after(10));
  CHECK(s.learning_rate(9) == doctest::Approx(1e-3));
  CHECK(s.learning_rate(10) == doctest::Approx(1e-3 / 20));
  CHECK(s.learning_rate(29) == doctest::Approx(1e-3));
  const plare::two_phase_schedule none{.lr = 1e-3, .first_phase = 0, .warmup = 20};
  CHECK(none.phase(0) == 1);
  CHECK(!none.restarts_after(0));
  CHECK(none.learning_rate(0) == doctest::Approx(1e-3));
  const auto bc = plare::two_phase_schedule::constant(1e-3);
  CHECK(bc.phase(1000000) == 0);
  CHECK(!bc.restarts_after(1000000));
}
}  // namespace experiment_test

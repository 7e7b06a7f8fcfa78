// SPDX-License-Identifier: MIT
// A PLARE run configured at compile time: every component is a type of one `plare::io::experiment`,
// so nothing is chosen by name and a wrong combination does not compile. The run generates
// point-mass behaviour data (expert and biased policy), labels segment pairs with a noisy teacher
// over the true return (equal labels below a gap, 20% flips), trains CPL with PLARE's
// ignore-equal filter and evaluates the policy.
//
//   point_mass_experiment [OUT_DIR] [PAIRS] [STEPS]     (defaults: a temporary folder, 2000, 3000)
//
// The same run by name, with the program: plare generate / label --teacher noisy / train.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/eval/evaluate.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>
#include <plare/io/experiment.hpp>
#include <string>

namespace {
/// The experiment: every part named by its type.
using teacher = plare::noisy_teacher<plare::oracle_teacher<plare::partial_return>>;
using point_mass_plare =
    plare::io::experiment<plare::mlp_policy<float>, plare::cpl_loss, plare::ignore_equal, teacher,
                          plare::first_middle_last>;
}  // namespace

int main(int argc, char** argv) try {
  namespace fs = std::filesystem;
  const fs::path out =
      argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "plare_point_mass_experiment";
  const plare::index pairs = argc > 2 ? std::stoll(argv[2]) : 2000;
  const plare::index steps = argc > 3 ? std::stoll(argv[3]) : 3000;
  fs::remove_all(out);
  fs::create_directories(out);

  // data: 400 episodes, half expert, half the biased policy, action noise 0.3
  plare::task_registry tasks;
  plare::register_point_mass(tasks);
  const auto& task = tasks.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options b;
  b.episodes = 400;
  b.mix = {{"expert", 0.5}, {"biased", 0.5}};
  b.noise = 0.3;
  plare::rng g(1);
  plare::io::save_dataset(out / "data", plare::generate_dataset<double>(task, env, b, g));
  const auto ds_label = plare::io::load_dataset<double>(out / "data");  // the teacher sees double
  const auto ds_train = plare::io::load_dataset<float>(out / "data");   // training runs in float

  point_mass_plare run{.teacher =
                           teacher(plare::oracle_teacher<plare::partial_return>({}),
                                   plare::noise_model{.equal_threshold = 0.05, .flip = 0.2})};
  plare::io::label_run_options lo;
  lo.store = out / "labels.store";
  lo.pairs = pairs;
  lo.seed = 2;
  const auto labels =
      run.label(ds_label, plare::uniform_pair_sampler{.segment_length = 25, .seed = 2}, lo);
  std::printf("labelled %lld pairs: %lld first, %lld second, %lld equal\n",
              static_cast<long long>(pairs), static_cast<long long>(labels.summary.counts.first),
              static_cast<long long>(labels.summary.counts.second),
              static_cast<long long>(labels.summary.counts.equal));

  plare::train_config cfg;
  cfg.hidden = {64, 64};
  cfg.dropout = 0.25;
  cfg.batch = 32;
  cfg.lr = 1e-3;
  cfg.seed = 1;
  cfg.scale_schedule(steps);  // PLARE's proportions: 40% BC, 2% warm-up
  auto trainer = run.make_trainer(cfg, ds_train, labels.preferences);
  trainer->run();

  auto eval_env = task.make_environment({});
  const auto r = plare::evaluate_policy(trainer->policy(), eval_env, 50,
                                        plare::evaluation_seed(cfg.seed, steps));
  std::printf(
      "point-mass success over %lld episodes after %lld updates (CPL after 40%% BC): %.1f%%\n",
      static_cast<long long>(r.episodes), static_cast<long long>(steps), 100 * r.success_rate);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "point_mass_experiment: %s\n", e.what());
  return 1;
}

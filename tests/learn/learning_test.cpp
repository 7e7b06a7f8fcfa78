// SPDX-License-Identifier: MIT
// Learning on the point-mass task: behaviour data mixes the expert with the biased policy, the
// oracle scores a segment by its agreement with the expert. Over 3 seeds CPL's held-out action
// error to the expert must be <= 0.3 x BC's on the same data, and still below BC's with 30% of
// the labels flipped.
#include <doctest/doctest.h>

#include <chrono>
#include <ctime>
#include <cstdio>
#include <plare/train/trainer.hpp>

#include "learn_test_util.hpp"

namespace {
/// Mean over held-out steps of |pi(s) - expert(s)|^2 (eval mode).
double held_out_error(const plare::mlp_policy<float>& p,
                      const plare::trajectory_dataset<float>& test) {
  const plare::index n = test.step_count();
  plare::matrix<float> out(2, n);
  p.act(test.observations(), out);
  double err = 0;
  plare::vector<double> e(2);
  for (plare::index c = 0; c < n; ++c) {
    const plare::vector<double> o = test.observations().col(c).cast<double>();
    plare::point_mass_expert(o, e);
    err += (out.col(c).cast<double>() - e).squaredNorm();
  }
  return err / static_cast<double>(n);
}

plare::train_config config(plare::algorithm algo, std::uint64_t seed) {
  plare::train_config c;
  c.algo = algo;
  c.hidden = {64, 64};
  c.dropout = 0.1;
  c.cpl = {.alpha = 0.1, .contrastive_bias = 0.5, .discount = 1.0};
  c.batch = 32;
  c.bc_steps = 150;
  c.steps = 450;
  c.warmup_steps = 100;
  c.lr = 2e-3;
  c.seed = seed;
  return c;
}

double train_and_measure(plare::algorithm algo, std::uint64_t seed,
                         const plare::trajectory_dataset<float>& ds,
                         const plare::preference_dataset& prefs,
                         const plare::trajectory_dataset<float>& test) {
  plare::trainer<float> t(config(algo, seed), ds,
                          plare::make_training_pairs(prefs, plare::soft_equal{}));
  t.run();
  return held_out_error(t.policy(), test);
}
}  // namespace

TEST_CASE("learning: CPL beats BC on mixed point-mass data, also with 30% flipped labels") {
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    CAPTURE(seed);
    const auto ds = plare_test::point_mass_data<float>(200, 100 + seed);
    const auto test = plare_test::point_mass_data<float>(40, 900 + seed);
    const auto clean = plare_test::oracle_labels(ds, 2000, 16, 200 + seed);
    const auto noisy = plare_test::oracle_labels(ds, 2000, 16, 200 + seed, 0.3);
    const double bc = train_and_measure(plare::algorithm::bc, seed, ds, clean, test);
    const double cpl = train_and_measure(plare::algorithm::cpl, seed, ds, clean, test);
    const double cpl_noisy = train_and_measure(plare::algorithm::cpl, seed, ds, noisy, test);
    std::printf(
        "seed %d: held-out action error to the expert: BC %.4f, CPL %.4f (%.3f x BC), CPL with "
        "30%% flipped %.4f (%.3f x BC)\n",
        static_cast<int>(seed), bc, cpl, cpl / bc, cpl_noisy, cpl_noisy / bc);
    CHECK(cpl <= 0.3 * bc);
    CHECK(cpl_noisy < bc);
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double cpu = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  std::printf("learning test: %.2f s wall, %.2f s CPU\n", secs, cpu);
  // printed, not asserted: speed is measured in the benchmarks (as ratios within one run), and
  // OpenMP's spin-waiting threads make CPU time on a shared machine no measure of our work
}

// SPDX-License-Identifier: MIT
// Training diagnostics (issue 25): the loss's regime per batch, the held-out label split and
// the preference accuracy on it, and the data-scaled temperature (alpha auto).
#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <set>
#include <plare/train/callbacks.hpp>
#include <plare/train/trainer.hpp>
#include <plare/train/validation.hpp>

#include "learn_test_util.hpp"

namespace {
bool same_bits(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

/// The regime of issue 25: 64-step segments of actions with noise std 1.4.
struct noisy_fixture {
  plare::trajectory_dataset<float> ds = plare_test::noisy_linear_data<float>(40, 100, 1.4, 3);
  std::vector<plare::training_pair> pairs =
      plare::make_training_pairs(plare_test::return_labels(ds, 160, 64, 4), plare::soft_equal{});
};
plare::train_config noisy_config() {
  plare::train_config c;
  c.hidden = {32, 32};
  c.dropout = 0.1;
  c.batch = 16;
  c.bc_steps = 60;
  c.steps = 100;
  c.warmup_steps = 10;
  c.lr = 3e-3;
  c.seed = 9;
  return c;
}

/// Median over the pairs' segments of |sum_t log pi| of the policy in evaluation mode, computed
/// directly from the dataset (not with the trainer's code).
double median_abs_sum(const plare::mlp_policy<float>& p, const plare::trajectory_dataset<float>& ds,
                      const std::vector<plare::training_pair>& pairs) {
  std::vector<double> v;
  for (const auto& tp : pairs)
    for (const plare::segment_ref& s : {tp.pair.first, tp.pair.second}) {
      const plare::segment_view<float> seg(ds, s);
      plare::matrix<float> mu(ds.action_dim(), s.length);
      p.act(seg.observations(), mu);
      const plare::matrix<float> a = seg.actions().cwiseMax(-(1 - 1e-5f)).cwiseMin(1 - 1e-5f);
      v.push_back((mu - a).cast<double>().colwise().squaredNorm().sum());
    }
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}
}  // namespace

TEST_CASE(
    "cpl_loss::batch_stats: score mean and spread, biased logit of the target, saturated share") {
  // L = 2, B = 3, alpha = 1: first segments score -1, -20, -3; second segments -2, -4, -30
  plare::matrix<double> logp(2, 6);
  logp << -0.5, -10, -1, -1, -2, -10,  //
      -0.5, -10, -2, -1, -2, -20;
  const std::vector<double> y{1, 0, 0.5}, w{1, 1, 1}, w0{1, 0, 1};
  const plare::cpl_loss loss({.alpha = 1.0, .contrastive_bias = 0.5});
  const auto s = loss.batch_stats(logp, y, w);
  CHECK(s.score_mean == doctest::Approx(-10.0));
  CHECK(s.score_std == doctest::Approx(std::sqrt(730.0 / 6)));
  // pair 0: y = 1, logit -2 + 0.5 = -1.5; pair 1: y = 0, -20 + 2 = -18 (saturated);
  // pair 2: y = 0.5, half of -30 + 1.5 = -28.5 and half of -3 + 15 = 12 (both saturated)
  CHECK(s.logit_mean == doctest::Approx((-1.5 - 18 - 8.25) / 3));
  CHECK(s.saturated == doctest::Approx(2.0 / 3));
  CHECK(s.accuracy == doctest::Approx(loss.accuracy(logp, y)));
  CHECK(s.accuracy == doctest::Approx(1.0 / 3));
  const auto s0 = loss.batch_stats(logp, y, w0);  // weight 0: out of the logit statistics
  CHECK(s0.logit_mean == doctest::Approx((-1.5 - 8.25) / 2));
  CHECK(s0.saturated == doctest::Approx(0.5));
  CHECK(plare::cpl_saturation_logit == doctest::Approx(std::log(99.0)));
}

TEST_CASE(
    "split_preferences: held-out labels never overlap the training pairs; the seed decides the "
    "split") {
  const auto ds = plare_test::point_mass_data<float>(20, 1);
  auto prefs = plare_test::oracle_labels(ds, 200, 8, 2);
  // copies of comparisons, also in swapped order: they must stay on one side
  for (int i = 0; i < 20; ++i) {
    auto r = prefs.records[static_cast<std::size_t>(i * 7)];
    if (i % 2) std::swap(r.pair.first, r.pair.second);
    prefs.records.push_back(r);
  }
  for (std::size_t i = 0; i < prefs.records.size(); ++i) prefs.records[i].raw = std::to_string(i);
  auto key = [](const plare::pair_ref& p) { return plare::detail::pair_key(p); };
  auto raws = [](const plare::preference_dataset& d) {
    std::vector<std::string> v;
    for (const auto& r : d.records) v.push_back(r.raw);
    return v;
  };
  const auto a = plare::split_preferences(prefs, 0.1, 7);
  CHECK(a.validation.size() >= 22);  // round(0.1 * 220), plus the copies of a held-out pair
  CHECK(a.validation.size() <= 26);
  CHECK(a.train.size() + a.validation.size() == prefs.size());
  std::set<decltype(key(prefs.records[0].pair))> train_keys;
  for (const auto& r : a.train.records) train_keys.insert(key(r.pair));
  for (const auto& r : a.validation.records) CHECK(train_keys.count(key(r.pair)) == 0);
  std::set<std::string> all;
  for (const auto& v : {raws(a.train), raws(a.validation)}) all.insert(v.begin(), v.end());
  CHECK(all.size() == prefs.records.size());  // every record exactly once
  const auto b = plare::split_preferences(prefs, 0.1, 7);
  CHECK(raws(a.validation) == raws(b.validation));
  CHECK(raws(a.train) == raws(b.train));
  CHECK(raws(plare::split_preferences(prefs, 0.1, 8).validation) != raws(a.validation));
  const auto none = plare::split_preferences(prefs, 0.0, 7);
  CHECK(none.validation.size() == 0);
  CHECK(raws(none.train) == raws(prefs));  // --val-fraction 0: the old training set, in order
  for (double bad : {-0.1, 1.0, std::nan("")}) {
    try {
      (void)plare::split_preferences(prefs, bad, 7);
      FAIL("accepted " << bad);
    } catch (const plare::usage_error& e) {
      CHECK(e.option() == "val_fraction");
    }
  }
}

TEST_CASE("preference_evaluator: held-out accuracy and loss as a direct computation gives them") {
  const auto ds = plare_test::point_mass_data<float>(20, 1);
  auto prefs = plare_test::oracle_labels(ds, 90, 8, 2);
  prefs.records[3].value = plare::label::equal();
  const auto pairs = plare::make_training_pairs(prefs, plare::soft_equal{});
  plare::train_config c;
  c.hidden = {16, 16};
  c.batch = 8;
  c.steps = 30;
  c.bc_steps = 10;
  c.warmup_steps = 5;
  c.lr = 3e-3;
  plare::trainer<float> t(c, ds, pairs);
  t.run();
  plare::preference_evaluator<float> ev(ds, pairs, 16);  // 90 pairs: 5 full chunks and a tail
  CHECK(ev.size() == 89);                                // the equal one has no right answer
  const auto m = ev(t.policy(), c.cpl);
  double hits = 0, loss = 0;
  for (const auto& p : pairs) {
    if (p.y == 0.5) continue;
    double a[2];
    int k = 0;
    for (const plare::segment_ref& s : {p.pair.first, p.pair.second}) {
      const plare::segment_view<float> seg(ds, s);
      plare::matrix<float> mu(2, s.length);
      t.policy().act(seg.observations(), mu);
      const plare::matrix<float> act = seg.actions().cwiseMax(-(1 - 1e-5f)).cwiseMin(1 - 1e-5f);
      a[k++] = -0.1 * (mu - act).cast<double>().colwise().squaredNorm().sum();
    }
    const bool second = p.y > 0.5;
    hits += (a[1] > a[0]) == second ? 1 : 0;
    const double u = second ? a[1] - 0.5 * a[0] : a[0] - 0.5 * a[1];
    loss += std::log1p(std::exp(-u));
  }
  CHECK(m.pairs == 89);
  CHECK(m.accuracy == doctest::Approx(hits / 89));
  CHECK(m.loss == doctest::Approx(loss / 89).epsilon(1e-4));
}

TEST_CASE(
    "noisy data (action noise 1.4, 64-step segments): CPL's alpha saturates nearly every pair") {
  noisy_fixture f;
  plare::trainer<float> t(noisy_config(), f.ds, f.pairs);
  std::vector<plare::step_stats> windows;
  plare::log_window_every logger{
      20, [&](const plare::step_stats& m, plare::index) { windows.push_back(m); }};
  t.run(logger);
  REQUIRE(windows.size() == 5);  // steps 20, 40, 60 (BC), 80, 100 (CPL)
  CHECK(windows[2].bc_phase);
  for (const auto& w : windows) {
    CAPTURE(w.step);
    CHECK(std::isfinite(w.grad_norm));
    CHECK(w.grad_norm > 0);
    if (w.bc_phase) continue;
    std::printf(
        "noisy data, alpha 0.1: step %lld A %.2f +- %.2f, logit %.2f, saturated %.3f, grad norm "
        "%.3g\n",
        static_cast<long long>(w.step + 1), w.score_mean, w.score_std, w.logit_mean, w.saturated,
        w.grad_norm);
    CHECK(w.saturated > 0.95);
    CHECK(w.score_mean < -10);  // about 64 x -2.3 x 0.1
    CHECK(w.logit_mean < -plare::cpl_saturation_logit);
  }
}

TEST_CASE("alpha auto: at the end of BC the median |A| over the training segments is the target") {
  noisy_fixture f;
  auto c = noisy_config();
  c.alpha_target = 2.3;
  plare::trainer<float> t(c, f.ds, f.pairs);
  for (plare::index i = 0; i < c.bc_steps - 1; ++i) t.train_step();
  CHECK_FALSE(t.alpha_state().chosen);
  CHECK(t.config().cpl.alpha == 0.1);
  t.train_step();  // the last BC update: alpha is chosen right after it
  const auto& a = t.alpha_state();
  REQUIRE(a.chosen);
  CHECK(a.at_step == c.bc_steps);
  CHECK(a.segments == 2 * static_cast<plare::index>(f.pairs.size()));
  CHECK(a.alpha == doctest::Approx(2.3 / a.median_abs_sum));
  CHECK(t.config().cpl.alpha == a.alpha);
  // measured independently, in evaluation mode (the choice used training mode with dropout)
  const double median = a.alpha * median_abs_sum(t.policy(), f.ds, f.pairs);
  std::printf("alpha auto: alpha %.4g, median |A| %.3f (target 2.3)\n", a.alpha, median);
  CHECK(std::abs(median - 2.3) < 0.1 * 2.3);
  // the CPL phase then runs unsaturated
  std::vector<plare::step_stats> windows;
  plare::log_window_every logger{
      20, [&](const plare::step_stats& m, plare::index) { windows.push_back(m); }};
  t.run(logger);
  REQUIRE(windows.size() == 2);
  for (const auto& w : windows) {
    CHECK_FALSE(w.bc_phase);
    CHECK(std::abs(w.score_mean) < 1.3 * 2.3);
    CHECK(w.saturated < 0.05);
  }
}

TEST_CASE("alpha auto: stopping at step k and restoring the state equals an unbroken run") {
  noisy_fixture f;
  auto c = noisy_config();
  c.alpha_target = 1.5;
  plare::trainer<float> full(c, f.ds, f.pairs);
  full.run();
  for (plare::index k : {30, 60, 75}) {  // before, at and after the choice
    CAPTURE(k);
    plare::trainer<float> first(c, f.ds, f.pairs);
    for (plare::index i = 0; i < k; ++i) first.train_step();
    plare::trainer<float> resumed(c, f.ds, f.pairs);
    auto p = resumed.policy().parameters();
    std::copy(first.policy().parameters().begin(), first.policy().parameters().end(), p.begin());
    resumed.optimizer().restore(first.optimizer().step_count(), first.optimizer().first_moment(),
                                first.optimizer().second_moment());
    resumed.restore(first.state());
    CHECK(resumed.alpha_state().chosen == (k >= 60));
    resumed.run();
    CHECK(resumed.config().cpl.alpha == full.config().cpl.alpha);
    CHECK(same_bits(full.policy().parameters(), resumed.policy().parameters()));
  }
  // without a BC phase alpha is chosen from the initial policy, before the first update
  c.bc_steps = 0;
  plare::trainer<float> t0(c, f.ds, f.pairs);
  t0.train_step();
  CHECK(t0.alpha_state().chosen);
  CHECK(t0.alpha_state().at_step == 0);
}

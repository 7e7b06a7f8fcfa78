// SPDX-License-Identifier: MIT
// CPL, score-variant and BC losses: hand-computed values, finite differences, extremes.
#include <doctest/doctest.h>

#include <cmath>
#include <plare/core/rng.hpp>
#include <plare/loss/bc.hpp>
#include <plare/loss/cpl.hpp>
#include <plare/loss/likelihood.hpp>
#include <vector>

namespace {
using md = plare::matrix<double>;

md random_logp(plare::index l, plare::index cols, plare::rng& g) {
  md m(l, cols);
  for (plare::index i = 0; i < m.size(); ++i) m.data()[i] = -4.0 * plare::uniform01(g);
  return m;
}

/// max relative error between `grad` and central differences of `f` at `x`.
template <class F>
double fd_error(md& x, const md& grad, F f) {
  double worst = 0;
  for (plare::index i = 0; i < x.size(); ++i) {
    const double h = 1e-6, old = x.data()[i];
    x.data()[i] = old + h;
    const double up = f();
    x.data()[i] = old - h;
    const double down = f();
    x.data()[i] = old;
    const double fd = (up - down) / (2 * h);
    worst = std::max(worst, std::abs(fd - grad.data()[i]) / std::max(1e-3, std::abs(fd)));
  }
  return worst;
}
}  // namespace

TEST_CASE("cpl_loss: values against hand-computed cases") {
  // one pair, L = 2: A1 = 0.1 * (-1 - 1) = -0.2, A2 = 0.1 * (-0.5 - 0.5) = -0.1
  md logp(2, 2);
  logp << -1.0, -0.5, -1.0, -0.5;
  const plare::cpl_loss loss({.alpha = 0.1, .contrastive_bias = 0.5, .discount = 1.0});
  std::vector<double> w{1.0};
  md d(2, 2);
  // y = 1: softplus(-(A2 - 0.5 A1)) = softplus(-(-0.1 + 0.1)) = log 2
  std::vector<double> y{1.0};
  CHECK(loss.value_and_gradient(logp, y, w, d) == doctest::Approx(std::log(2.0)).epsilon(1e-14));
  // dl/dA2 = -sigmoid(0) = -0.5, dl/dA1 = 0.5 * 0.5 = 0.25; dlogp = alpha * dA
  CHECK(d(0, 1) == doctest::Approx(-0.05));
  CHECK(d(1, 0) == doctest::Approx(0.025));
  // y = 0: softplus(-(A1 - 0.5 A2)) = softplus(0.15) = log(1 + e^0.15) = 0.770957...
  y = {0.0};
  CHECK(loss.value(logp, y, w) == doctest::Approx(0.77095705).epsilon(1e-7));
  // y = 0.5: the average of both (CPL's soft label)
  y = {0.5};
  CHECK(loss.value(logp, y, w) ==
        doctest::Approx(0.5 * (std::log(2.0) + 0.77095705)).epsilon(1e-7));
  // gamma = 0.5: A1 = 0.1 * (-1 - 0.5) = -0.15, A2 = 0.1 * (-0.5 - 0.25) = -0.075
  // y = 1: softplus(-(-0.075 + 0.075)) = log 2
  const plare::cpl_loss discounted({.alpha = 0.1, .contrastive_bias = 0.5, .discount = 0.5});
  y = {1.0};
  CHECK(discounted.value(logp, y, w) == doctest::Approx(std::log(2.0)).epsilon(1e-14));
}

TEST_CASE("cpl_loss: weight-0 pairs stay in the mean's denominator") {
  md logp(2, 4);
  logp << -1.0, -3.0, -0.5, -0.25, -1.0, -2.0, -0.5, -0.75;
  const plare::cpl_loss loss;
  std::vector<double> y{1.0, 0.0}, w_both{1.0, 1.0}, w_first{1.0, 0.0}, y1{1.0}, w1{1.0};
  md first_only(2, 2);
  first_only << -1.0, -0.5, -1.0, -0.5;
  const double l1 = loss.value(first_only, y1, w1);
  CHECK(loss.value(logp, y, w_first) == doctest::Approx(l1 / 2).epsilon(1e-14));
  CHECK(loss.value(logp, y, w_both) > loss.value(logp, y, w_first));
  md d(2, 4);
  loss.value_and_gradient(logp, y, w_first, d);
  CHECK(d.col(1).cwiseAbs().maxCoeff() == 0.0);
  CHECK(d.col(3).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("cpl_loss: gradient matches finite differences (alpha, lambda, gamma, soft, weight 0)") {
  plare::rng g(17);
  const plare::index l = 5, b = 6;
  std::vector<double> y{0.0, 1.0, 0.5, 0.3, 1.0, 0.0}, w{1.0, 0.0, 1.0, 0.5, 2.0, 1.0};
  for (double alpha : {0.1, 1.0})
    for (double lambda : {0.25, 0.5, 1.0})
      for (double gamma : {1.0, 0.9}) {
        CAPTURE(alpha);
        CAPTURE(lambda);
        CAPTURE(gamma);
        const plare::cpl_loss loss({.alpha = alpha, .contrastive_bias = lambda, .discount = gamma});
        md logp = random_logp(l, 2 * b, g);
        md d(l, 2 * b);
        loss.value_and_gradient(logp, y, w, d);
        CHECK(fd_error(logp, d, [&] { return loss.value(logp, y, w); }) < 1e-6);
      }
}

TEST_CASE("cpl_loss: no overflow or NaN at |segment score| = 1e4") {
  const plare::cpl_loss loss({.alpha = 1.0, .contrastive_bias = 0.5, .discount = 1.0});
  md logp(1, 2);
  logp << -1e4, 0.0;  // A1 = -1e4, A2 = 0
  md d(1, 2);
  std::vector<double> w{1.0};
  std::vector<double> y{0.0};  // the terrible segment preferred: loss ~ 1e4
  const double v = loss.value_and_gradient(logp, y, w, d);
  CHECK(std::isfinite(v));
  CHECK(v == doctest::Approx(1e4));  // softplus(-(A1 - 0.5 A2)) = softplus(1e4)
  CHECK(std::isfinite(d(0, 0)));
  CHECK(std::isfinite(d(0, 1)));
  y = {1.0};  // the good segment preferred: loss ~ e^-5000, gradient ~ 0
  const double v2 = loss.value_and_gradient(logp, y, w, d);
  CHECK(std::isfinite(v2));
  CHECK(v2 >= 0.0);
  CHECK(v2 < 1e-300);
  logp << 1e4, -1e4;  // scores of +-1e4 in float too
  plare::matrix<float> lf = logp.cast<float>(), df(1, 2);
  std::vector<float> yf{0.5f}, wf{1.0f};
  const float vf = loss.value_and_gradient(lf, yf, wf, df);
  CHECK(std::isfinite(vf));
  CHECK(std::isfinite(df(0, 0)));
  CHECK(std::isfinite(df(0, 1)));
}

TEST_CASE("cpl_loss: preference accuracy as CPL logs it (unbiased, round half to even)") {
  const plare::cpl_loss loss({.alpha = 0.1, .contrastive_bias = 0.1, .discount = 1.0});
  md logp(1, 6);
  // pairs: (A1, A2) = (-1, -2), (-2, -1), (-1, -1)
  logp << -1.0, -2.0, -1.0, -2.0, -1.0, -1.0;
  CHECK(loss.accuracy(logp, std::vector<double>{0.0, 1.0, 0.0}) == doctest::Approx(1.0));
  CHECK(loss.accuracy(logp, std::vector<double>{1.0, 0.0, 1.0}) == doctest::Approx(0.0));
  // y = 0.5 rounds to 0 ("first"): pair 1 (first better) counts as right, pair 2 as wrong
  CHECK(loss.accuracy(logp, std::vector<double>{0.5, 0.5, 0.5}) == doctest::Approx(2.0 / 3.0));
}

TEST_CASE("cpl_loss: bad options name the option") {
  try {
    plare::cpl_loss l({.alpha = 0.1, .contrastive_bias = 0.0, .discount = 1.0});
    FAIL("lambda = 0 accepted");
  } catch (const plare::config_error& e) {
    CHECK(e.option() == "bias");
  }
  CHECK_THROWS_AS(plare::cpl_loss({.alpha = 0.1, .contrastive_bias = 1.5, .discount = 1.0}),
                  plare::config_error);
  CHECK_THROWS_WITH_AS(plare::cpl_loss({.alpha = -1.0, .contrastive_bias = 0.5, .discount = 1.0}),
                       doctest::Contains("alpha"), plare::config_error);
  CHECK_THROWS_WITH_AS(plare::cpl_loss({.alpha = 0.1, .contrastive_bias = 0.5, .discount = 0.0}),
                       doctest::Contains("discount"), plare::config_error);
}

TEST_CASE("cpl_score_loss: hand-computed case and finite differences") {
  const plare::cpl_score_loss loss({.alpha = 1.0, .contrastive_bias = 0.5, .discount = 1.0});
  md logp(1, 3);
  logp << -1.0, -2.0, -3.0;
  // scores rank segment 2 < segment 0 < segment 1: pairs (2,0), (2,1), (0,1), later preferred
  std::vector<double> scores{0.5, 0.9, 0.1};
  const double expect =
      (plare::detail::softplus(-(-1.0 + 0.5 * 3.0)) + plare::detail::softplus(-(-2.0 + 0.5 * 3.0)) +
       plare::detail::softplus(-(-2.0 + 0.5 * 1.0))) /
      3.0;
  CHECK(loss.value(logp, scores) == doctest::Approx(expect).epsilon(1e-14));
  CHECK(std::abs(std::log1p(std::exp(-0.5)) - plare::detail::softplus(-0.5)) < 1e-15);
  plare::rng g(4);
  for (double lambda : {0.5, 1.0})
    for (double gamma : {1.0, 0.8}) {
      const plare::cpl_score_loss l2({.alpha = 0.3, .contrastive_bias = lambda, .discount = gamma});
      md lp = random_logp(4, 7, g);
      std::vector<double> s(7);
      for (auto& v : s) v = plare::uniform01(g);
      md d(4, 7);
      l2.value_and_gradient(lp, s, d);
      CHECK(fd_error(lp, d, [&] { return l2.value(lp, s); }) < 1e-6);
    }
}

TEST_CASE("bc_loss: mean NLL on all data or on the preferred segments; finite differences") {
  md logp(2, 4);
  logp << -1.0, -2.0, -3.0, -4.0, -1.0, -2.0, -3.0, -4.0;
  std::vector<double> y{1.0, 0.5};
  md d(2, 4);
  const plare::bc_loss all(plare::bc_data::all), pos(plare::bc_data::preferred);
  CHECK(all.value_and_gradient(logp, y, d) == doctest::Approx(2.5));
  // preferred: pair 0 -> segment 2 (col 2, -3), pair 1 equal -> both (cols 1 and 3): (3 + 2 + 4) /
  // 3
  CHECK(pos.value_and_gradient(logp, y, d) == doctest::Approx(3.0));
  CHECK(d(0, 0) == 0.0);
  plare::rng g(8);
  md lp = random_logp(3, 6, g);
  std::vector<double> y3{0.0, 1.0, 0.5};
  md d3(3, 6), scratch(3, 6);
  for (const plare::bc_loss* l : {&all, &pos}) {
    l->value_and_gradient(lp, y3, d3);
    CHECK(fd_error(lp, d3, [&] { return l->value_and_gradient(lp, y3, scratch); }) < 1e-6);
  }
}

TEST_CASE("squared-error log-likelihood and its backward pass") {
  md mu(2, 3), a(2, 3);
  mu << 0.5, 0.0, -0.5, 0.25, 1.0, 0.0;
  a << 0.0, 0.0, 0.5, 0.25, 0.0, 1.0;
  md diff, logp(1, 3), dmu;
  plare::squared_error_log_likelihood<double>(mu, a, diff, logp);
  CHECK(logp(0, 0) == doctest::Approx(-0.25));
  CHECK(logp(0, 1) == doctest::Approx(-1.0));
  CHECK(logp(0, 2) == doctest::Approx(-2.0));
  md dl(1, 3);
  dl << 1.0, 2.0, 3.0;
  plare::squared_error_backward<double>(diff, dl, dmu);
  CHECK(dmu(0, 0) == doctest::Approx(-1.0));  // -2 * 1 * 0.5
  CHECK(dmu(1, 2) == doctest::Approx(6.0));   // -2 * 3 * (0 - 1)
  md clipped = a;
  plare::clip_actions<double>(clipped);
  CHECK(clipped(1, 2) == doctest::Approx(1.0 - 1e-5).epsilon(1e-15));
}

TEST_CASE("cpl_score_loss: no overflow or NaN at |segment score| = 1e4; float agrees with double") {
  const plare::cpl_score_loss loss({.alpha = 1.0, .contrastive_bias = 0.5, .discount = 1.0});
  md logp(1, 3);
  logp << -1e4, 0.0, -5e3;
  const std::vector<double> scores{1.0, 0.0, 0.5};  // the worst segment ranked best
  md d(1, 3);
  const double v = loss.value_and_gradient(logp, scores, d);
  CHECK(std::isfinite(v));
  CHECK(v > 1e3);
  CHECK(d.allFinite());
  plare::matrix<float> lf = logp.cast<float>(), df(1, 3);
  const float vf = loss.value_and_gradient(lf, scores, df);
  CHECK(static_cast<double>(vf) == doctest::Approx(v).epsilon(1e-6));
  CHECK(df.allFinite());
}

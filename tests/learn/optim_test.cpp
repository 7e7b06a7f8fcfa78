// SPDX-License-Identifier: MIT
// Adam and SGD against steps computed by hand.
#include <doctest/doctest.h>

#include <cmath>
#include <plare/optim/adam.hpp>
#include <plare/optim/sgd.hpp>
#include <vector>

TEST_CASE("adam: two steps computed by hand (PyTorch semantics)") {
  plare::adam<double> opt({.learning_rate = 0.1});
  std::vector<double> p{1.0}, g{0.5};
  opt.step(p, g);
  // m = 0.05, v = 0.00025, step size = 0.1 / 0.1 = 1, denom = sqrt(0.00025 / 0.001) + 1e-8 = 0.5 +
  // 1e-8
  CHECK(p[0] == doctest::Approx(1.0 - 0.05 / (0.5 + 1e-8)).epsilon(1e-15));
  g[0] = -1.0;
  opt.step(p, g);
  // m = 0.045 - 0.1 = -0.055, v = 0.00024975 + 0.001 = 0.00124975,
  // step size = 0.1 / (1 - 0.81) , denom = sqrt(0.00124975 / (1 - 0.998001)) + 1e-8
  const double p1 = 1.0 - 0.05 / (0.5 + 1e-8);
  CHECK(p[0] ==
        doctest::Approx(p1 + (0.1 / 0.19) * 0.055 / (std::sqrt(0.00124975 / 0.001999) + 1e-8))
            .epsilon(1e-13));
  CHECK(opt.step_count() == 2);
  opt.reset();
  CHECK(opt.step_count() == 0);
  // after a reset the first step is again a sign step of size lr
  std::vector<double> q{0.0}, h{-3.0};
  opt.step(q, h);
  CHECK(q[0] == doctest::Approx(0.1).epsilon(1e-7));
}

TEST_CASE("adam: weight decay is added to the gradient; lr 0 leaves parameters unchanged") {
  plare::adam<float> opt({.learning_rate = 0.01, .weight_decay = 0.5});
  std::vector<float> p{2.0f}, g{0.0f};
  opt.step(p, g);  // effective gradient 1.0: sign step of size lr
  CHECK(p[0] == doctest::Approx(1.99).epsilon(1e-6));
  opt.set_learning_rate(0.0);
  opt.step(p, g);
  CHECK(p[0] == doctest::Approx(1.99).epsilon(1e-6));
  CHECK_THROWS_AS(opt.set_learning_rate(-1.0), plare::config_error);
  CHECK_THROWS_AS(plare::adam<float>({.learning_rate = 1e-3, .beta1 = 1.0}), plare::config_error);
}

TEST_CASE("sgd: plain and momentum steps by hand") {
  plare::sgd<double> plain({.learning_rate = 0.1});
  std::vector<double> p{1.0}, g{2.0};
  plain.step(p, g);
  CHECK(p[0] == doctest::Approx(0.8));
  plare::sgd<double> mom({.learning_rate = 0.1, .momentum = 0.9});
  p = {1.0};
  mom.step(p, g);  // buf = 2
  mom.step(p, g);  // buf = 0.9 * 2 + 2 = 3.8
  CHECK(p[0] == doctest::Approx(1.0 - 0.2 - 0.38));
}

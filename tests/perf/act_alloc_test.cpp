// SPDX-License-Identifier: MIT
// Eval-mode `act` on one observation (the 10 Hz controller's call) allocates nothing: no
// operator new and no Eigen heap allocation (EIGEN_RUNTIME_NO_MALLOC, checked by eigen_assert).
#include "../alloc_counter.hpp"  // first: it sets Eigen macros

#include <doctest/doctest.h>

#include <plare/nn/mlp_policy.hpp>

TEST_CASE("act on one observation at the paper's shapes allocates nothing") {
  plare::rng g(1);
  plare::mlp_config c;
  c.observation_dim = 35;
  c.action_dim = 4;
  c.hidden = {512, 512};
  c.dropout = 0.25;
  const plare::mlp_policy<float> p(c, g);
  plare::matrix<float> x(35, 1), a(4, 1);
  for (plare::index i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(plare::normal(g));
  p.act(x, a);
  Eigen::internal::set_is_malloc_allowed(false);
  const long n0 = news.load(), e0 = eigen_mallocs.load();
  for (int r = 0; r < 10; ++r) p.act(x, a);
  const long n1 = news.load(), e1 = eigen_mallocs.load();
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(n1 == n0);
  CHECK(e1 == e0);
  CHECK(a.cwiseAbs().maxCoeff() <= 1.0f);
  // a batch too wide for the stack takes the heap path and still works
  plare::matrix<float> xs(35, 8), as(4, 8);
  xs.setRandom();
  p.act(xs, as);
  CHECK(as.cwiseAbs().maxCoeff() <= 1.0f);
}

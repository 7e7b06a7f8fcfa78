// SPDX-License-Identifier: MIT
// The dropout MLP policy: initialisation, modes, finite-difference gradients.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <plare/nn/mlp_policy.hpp>
#include <vector>

namespace {
plare::mlp_config small_config(double dropout) {
  plare::mlp_config c;
  c.observation_dim = 3;
  c.action_dim = 2;
  c.hidden = {6, 5};
  c.dropout = dropout;
  return c;
}
plare::matrix<double> random_matrix(plare::index r, plare::index c, plare::rng& g,
                                    double scale = 1.0) {
  plare::matrix<double> m(r, c);
  for (plare::index i = 0; i < m.size(); ++i) m.data()[i] = scale * plare::normal(g);
  return m;
}
}  // namespace

TEST_CASE("mlp_policy: orthogonal weights, zero biases, one contiguous parameter vector") {
  plare::rng g(7);
  plare::mlp_config c;
  c.observation_dim = 35;
  c.action_dim = 4;  // the paper's 35-512-512-4
  plare::mlp_policy<double> p(c, g);
  CHECK(p.parameter_count() == 35 * 512 + 512 + 512 * 512 + 512 + 512 * 4 + 4);  // about 283.7k
  for (plare::index l = 0; l < p.layer_count(); ++l) {
    const plare::matrix<double> w = p.weight(l);
    const plare::matrix<double> gram = w.rows() >= w.cols()
                                           ? plare::matrix<double>(w.transpose() * w)
                                           : plare::matrix<double>(w * w.transpose());
    CHECK((gram - plare::matrix<double>::Identity(gram.rows(), gram.cols())).cwiseAbs().maxCoeff() <
          1e-10);
    CHECK(p.bias(l).cwiseAbs().maxCoeff() == 0.0);
  }
  // views alias the flat vector
  p.weight(1)(2, 3) = 42.0;
  CHECK(p.parameters()[static_cast<std::size_t>(35 * 512 + 512 + 3 * 512 + 2)] == 42.0);
}

TEST_CASE("mlp_policy: same seed gives identical weights bit for bit; float and double") {
  plare::rng g1(3), g2(3), g3(4);
  plare::mlp_policy<float> a(small_config(0.2), g1), b(small_config(0.2), g2),
      c(small_config(0.2), g3);
  CHECK(std::memcmp(a.parameters().data(), b.parameters().data(), a.parameters().size_bytes()) ==
        0);
  CHECK(std::memcmp(a.parameters().data(), c.parameters().data(), a.parameters().size_bytes()) !=
        0);
}

TEST_CASE("mlp_policy: bad configurations name the option") {
  plare::rng g(1);
  auto c = small_config(-0.1);
  CHECK_THROWS_WITH_AS(plare::mlp_policy<float>(c, g), doctest::Contains("dropout"),
                       plare::config_error);
  c = small_config(1.0);
  CHECK_THROWS_AS(plare::mlp_policy<float>(c, g), plare::config_error);
  c = small_config(0.1);
  c.hidden.clear();
  try {
    plare::mlp_policy<float> p(c, g);
    FAIL("empty hidden list accepted");
  } catch (const plare::config_error& e) {
    CHECK(e.option() == "hidden");
  }
  c = small_config(0.1);
  c.hidden = {4, 0};
  CHECK_THROWS_AS(plare::mlp_policy<float>(c, g), plare::config_error);
}

TEST_CASE("mlp_policy: dropout only in training; eval output equals a mask-free forward pass") {
  plare::rng g(11);
  plare::mlp_policy<double> p(small_config(0.5), g);
  const plare::matrix<double> x = random_matrix(3, 9, g);
  plare::matrix<double> eval(2, 9), eval2(2, 9);
  p.act(x, eval);
  p.act(x, eval2);
  CHECK(eval == eval2);  // deterministic
  p.prepare(9);
  for (auto& m : p.masks()) m.setOnes();  // keep everything unscaled: training pass == eval pass
  const plare::matrix<double> y = p.forward_fixed_masks(x);
  CHECK((y - eval).cwiseAbs().maxCoeff() < 1e-15);
  const plare::matrix<double> y1 = p.forward_train(x, g);  // random masks change the output
  CHECK((y1 - eval).cwiseAbs().maxCoeff() > 1e-6);
  CHECK(eval.cwiseAbs().maxCoeff() <= 1.0);
}

TEST_CASE("mlp_policy: dropout masks are 0 or 1/(1-p) at rate p, drawn in bulk from the rng") {
  plare::rng g(5);
  plare::mlp_config c = small_config(0.25);
  c.hidden = {256, 256};
  plare::mlp_policy<float> p(c, g);
  const plare::matrix<float> x = random_matrix(3, 200, g).cast<float>();
  plare::rng d1(9), d2(9);
  p.forward_train(x, d1);
  const std::vector<plare::matrix<float>> m1 = p.masks();
  p.forward_train(x, d2);
  CHECK(m1[0] == p.masks()[0]);  // same generator state, same masks
  double zeros = 0;
  for (plare::index i = 0; i < m1[0].size(); ++i) {
    const float v = m1[0].data()[i];
    CHECK((v == 0.0f || std::abs(v - 1.0f / 0.75f) < 1e-6f));
    zeros += v == 0.0f ? 1 : 0;
  }
  CHECK(zeros / static_cast<double>(m1[0].size()) == doctest::Approx(0.25).epsilon(0.03));
}

TEST_CASE("mlp_policy: backward matches finite differences (double, fixed dropout masks)") {
  for (double dropout : {0.0, 0.3}) {
    CAPTURE(dropout);
    plare::rng g(21);
    plare::mlp_policy<double> p(small_config(dropout), g);
    // move biases off zero so every term of the gradient is exercised
    for (auto& v : p.parameters()) v += 0.1 * plare::normal(g);
    const plare::index n = 7;
    const plare::matrix<double> x = random_matrix(3, n, g);
    const plare::matrix<double> c = random_matrix(2, n, g);  // loss = sum(c .* y)
    p.prepare(n);
    if (dropout > 0)
      for (auto& m : p.masks())
        for (plare::index i = 0; i < m.size(); ++i)
          m.data()[i] = plare::uniform01(g) < dropout ? 0.0 : 1.0 / (1 - dropout);
    auto loss = [&] { return (c.array() * p.forward_fixed_masks(x).array()).sum(); };
    loss();
    std::vector<double> grad(static_cast<std::size_t>(p.parameter_count()));
    p.backward(c, grad);
    double worst = 0;
    auto params = p.parameters();
    for (std::size_t i = 0; i < params.size(); ++i) {
      const double h = 1e-6, old = params[i];
      params[i] = old + h;
      const double up = loss();
      params[i] = old - h;
      const double down = loss();
      params[i] = old;
      const double fd = (up - down) / (2 * h);
      worst = std::max(worst, std::abs(fd - grad[i]) / std::max(1.0, std::abs(fd)));
    }
    CHECK(worst < 1e-7);
  }
}

TEST_CASE("mlp_policy: the gradient has to have the parameters' size") {
  plare::rng g(2);
  plare::mlp_policy<double> p(small_config(0.0), g);
  const plare::matrix<double> x = random_matrix(3, 4, g);
  p.forward_train(x, g);
  std::vector<double> grad(3);
  CHECK_THROWS_AS(p.backward(plare::matrix<double>::Ones(2, 4), grad), plare::config_error);
}

TEST_CASE("mlp_policy: float and double agree given the same parameters") {
  plare::rng g1(13), g2(13);
  plare::mlp_policy<double> pd(small_config(0.0), g1);
  plare::mlp_policy<float> pf(small_config(0.0), g2);
  plare::rng g(14);
  const plare::matrix<double> x = random_matrix(3, 6, g);
  plare::matrix<double> yd(2, 6);
  plare::matrix<float> yf(2, 6);
  pd.act(x, yd);
  pf.act(x.cast<float>(), yf);
  CHECK((yd - yf.cast<double>()).cwiseAbs().maxCoeff() < 1e-5);
  // the same normals, cast: initial weights differ only by float rounding
  for (std::size_t i = 0; i < pd.parameters().size(); ++i)
    CHECK(static_cast<float>(pd.parameters()[i]) == pf.parameters()[i]);
}

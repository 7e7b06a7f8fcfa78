// SPDX-License-Identifier: MIT
// The optimised training passes (tiled, fused, split over threads, counter-based dropout masks)
// agree with plain reference maths written out here: whole-matrix Eigen expressions, fixed masks,
// double, to 1e-12 relative (issue 4). The reference is deliberately naive so that a faster
// mlp_policy, likelihood or loss can never silently change the maths.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <vector>

#include <plare/loss/cpl.hpp>
#include <plare/loss/likelihood.hpp>
#include <plare/nn/bf16.hpp>
#include <plare/nn/gemm.hpp>
#include <plare/nn/mlp_policy.hpp>

namespace {

using mat = plare::matrix<double>;
using plare::index;

mat random_matrix(index r, index c, plare::rng& g, double scale = 1.0) {
  mat m(r, c);
  for (index i = 0; i < m.size(); ++i) m.data()[i] = scale * plare::normal(g);
  return m;
}

/// max |a - b| / max |b|: a norm-wise relative error (elementwise would blow up at zeros).
double rel_err(const mat& a, const mat& b) {
  REQUIRE(a.rows() == b.rows());
  REQUIRE(a.cols() == b.cols());
  const double scale = std::max(b.cwiseAbs().maxCoeff(), 1e-300);
  return (a - b).cwiseAbs().maxCoeff() / scale;
}

plare::mlp_config config(double dropout) {
  plare::mlp_config c;
  c.observation_dim = 35;  // the paper's input and output, narrower hidden layers (speed)
  c.action_dim = 4;
  c.hidden = {64, 48};
  c.dropout = dropout;
  return c;
}

/// The reference network: z = W a + b, h = max(z .* m, 0), y = tanh(W h + b); backward by the
/// chain rule on whole matrices.
struct reference {
  const plare::mlp_policy<double>& p;
  std::vector<mat> masks;  ///< empty: no dropout
  std::vector<mat> h;
  mat y;
  /// true: every product's operands rounded to bf16 first (what a bf16 policy computes, with
  /// double sums)
  bool bf16 = false;

  mat r(const mat& m) const {
    if (!bf16) return m;
    return m.unaryExpr([](double v) {
      return double(plare::detail::from_bf16(plare::detail::to_bf16(static_cast<float>(v))));
    });
  }

  const mat& forward(const mat& x) {
    h.clear();
    mat a = x;
    const index last = p.layer_count() - 1;
    for (index l = 0; l < last; ++l) {
      mat z = r(p.weight(l)) * r(a);
      z.colwise() += p.bias(l);
      if (!masks.empty()) z.array() *= masks[static_cast<std::size_t>(l)].array();
      a = z.cwiseMax(0.0);
      h.push_back(a);
    }
    y = r(p.weight(last)) * r(a);
    y.colwise() += p.bias(last);
    y = y.array().tanh().matrix();
    return y;
  }
  /// dLoss/dparameters laid out like `parameters()`, one block per layer: weight then bias.
  std::vector<mat> backward(const mat& x, const mat& d_out) const {
    std::vector<mat> out;
    const index last = p.layer_count() - 1;
    mat dz = (d_out.array() * (1.0 - y.array().square())).matrix();
    std::vector<mat> blocks(static_cast<std::size_t>(2 * p.layer_count()));
    for (index l = last; l >= 0; --l) {
      const mat& in = l == 0 ? x : h[static_cast<std::size_t>(l) - 1];
      blocks[static_cast<std::size_t>(2 * l)] = r(dz) * r(in).transpose();
      blocks[static_cast<std::size_t>(2 * l + 1)] = dz.rowwise().sum();
      if (l > 0) {
        mat dh = r(p.weight(l)).transpose() * r(dz);
        const mat& hl = h[static_cast<std::size_t>(l) - 1];
        mat dmask = (hl.array() > 0.0).cast<double>().matrix();
        if (!masks.empty()) dmask.array() *= masks[static_cast<std::size_t>(l) - 1].array();
        dz = (dh.array() * dmask.array()).matrix();
      }
    }
    return blocks;
  }
};

/// Splits a flat gradient into the same per-layer blocks as `reference::backward`.
std::vector<mat> split(const plare::mlp_policy<double>& p, const std::vector<double>& grad) {
  std::vector<mat> blocks;
  std::size_t off = 0;
  for (index l = 0; l < p.layer_count(); ++l) {
    const index r = p.out_dim(l), c = p.in_dim(l);
    blocks.push_back(Eigen::Map<const mat>(grad.data() + off, r, c));
    off += static_cast<std::size_t>(r * c);
    blocks.push_back(Eigen::Map<const mat>(grad.data() + off, r, 1));
    off += static_cast<std::size_t>(r);
  }
  REQUIRE(off == grad.size());
  return blocks;
}

void check_blocks(const std::vector<mat>& got, const std::vector<mat>& want) {
  REQUIRE(got.size() == want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    CAPTURE(i);
    CHECK(rel_err(got[i], want[i]) < 1e-12);
  }
}

/// Several tiles and a ragged last one.
constexpr index columns = 3 * plare::mlp_policy<double>::tile_columns + 37;

struct threads_fixture {
  threads_fixture() {
#ifdef _OPENMP
    Eigen::setNbThreads(2);
#endif
  }
};

}  // namespace

TEST_CASE_FIXTURE(threads_fixture,
                  "fast path == reference: fixed dropout masks, forward and backward (double)") {
  for (double p_drop : {0.0, 0.25}) {
    CAPTURE(p_drop);
    plare::rng g(31);
    plare::mlp_policy<double> p(config(p_drop), g);
    for (auto& v : p.parameters()) v += 0.05 * plare::normal(g);  // non-zero biases
    const mat x = random_matrix(35, columns, g);
    const mat d_out = random_matrix(4, columns, g);
    p.prepare(columns);
    reference ref{p, {}, {}, {}};
    if (p_drop > 0)
      for (auto& m : p.masks()) {
        for (index i = 0; i < m.size(); ++i)
          m.data()[i] = plare::uniform01(g) < p_drop ? 0.0 : 1.0 / (1 - p_drop);
        ref.masks.push_back(m);
      }
    const mat y = p.forward_fixed_masks(x);
    CHECK(rel_err(y, ref.forward(x)) < 1e-12);
    std::vector<double> grad(static_cast<std::size_t>(p.parameter_count()));
    p.backward(d_out, grad);
    check_blocks(split(p, grad), ref.backward(x, d_out));
  }
}

TEST_CASE_FIXTURE(threads_fixture,
                  "fast path == reference: masks drawn in the pass, written out by masks()") {
  plare::rng g(32);
  plare::mlp_policy<double> p(config(0.25), g);
  for (auto& v : p.parameters()) v += 0.05 * plare::normal(g);
  const mat x = random_matrix(35, columns, g);
  const mat d_out = random_matrix(4, columns, g);
  plare::rng d(5);
  const mat y = p.forward_train(x, d);
  std::vector<double> grad(static_cast<std::size_t>(p.parameter_count()));
  p.backward(d_out, grad);
  reference ref{p, p.masks(), {}, {}};
  double zeros = 0, total = 0;
  for (const mat& m : ref.masks) {
    REQUIRE(m.cols() == columns);
    for (index i = 0; i < m.size(); ++i) {
      const double v = m.data()[i];
      CHECK((v == 0.0 || v == 1.0 / 0.75));
      zeros += v == 0.0 ? 1 : 0;
    }
    total += static_cast<double>(m.size());
  }
  CHECK(zeros / total == doctest::Approx(0.25).epsilon(0.03));
  CHECK(rel_err(y, ref.forward(x)) < 1e-12);
  check_blocks(split(p, grad), ref.backward(x, d_out));
  // the written-out masks drive forward_fixed_masks to the same means, bit for bit
  const mat y_fixed = p.forward_fixed_masks(x);
  CHECK(y_fixed == y);
  // a new draw gives new masks; the same generator state the same ones
  plare::rng d2(5);
  CHECK(p.forward_train(x, d2) == y);
  CHECK(p.forward_train(x, d2) != y);
}

TEST_CASE_FIXTURE(threads_fixture,
                  "fast path == reference: eval-mode act, one column and a batch") {
  plare::rng g(33);
  plare::mlp_policy<double> p(config(0.25), g);
  for (auto& v : p.parameters()) v += 0.05 * plare::normal(g);
  for (index n : {index{1}, index{2}, columns}) {
    CAPTURE(n);
    const mat x = random_matrix(35, n, g);
    mat a(4, n);
    p.act(x, a);
    reference ref{p, {}, {}, {}};
    CHECK(rel_err(a, ref.forward(x).cwiseMax(-1.0).cwiseMin(1.0)) < 1e-12);
  }
}

TEST_CASE_FIXTURE(threads_fixture,
                  "fast path == reference: likelihood + CPL loss + policy, the full gradient") {
  // B = 6 pairs of L = 50 steps: 600 columns (3 tiles); the reference writes CPL's loss out
  // per pair (algorithm.md A.2-A.3) with the squared-error log-likelihood of A.1
  constexpr index b = 6, len = 50, n = 2 * b * len;
  plare::rng g(34);
  plare::mlp_policy<double> p(config(0.25), g);
  for (auto& v : p.parameters()) v += 0.05 * plare::normal(g);
  const mat x = random_matrix(35, n, g);
  const mat act = random_matrix(4, n, g, 0.5).array().tanh().matrix();
  std::vector<double> y{0, 1, 0.5, 1, 0, 1}, w{1, 1, 1, 0, 1, 0.5};
  plare::cpl_options o;
  o.alpha = 0.1;
  o.contrastive_bias = 0.5;

  p.prepare(n);
  reference ref{p, {}, {}, {}};
  for (auto& m : p.masks()) {
    for (index i = 0; i < m.size(); ++i)
      m.data()[i] = plare::uniform01(g) < 0.25 ? 0.0 : 1.0 / 0.75;
    ref.masks.push_back(m);
  }
  // optimised chain, as the trainer runs it
  const mat mu = p.forward_fixed_masks(x);
  mat diff, logp(len, 2 * b), d_logp(len, 2 * b), d_mu;
  plare::squared_error_log_likelihood<double>(mu, act, diff, logp);
  const plare::cpl_loss loss(o);
  const double value = loss.value_and_gradient(logp, y, w, d_logp);
  plare::squared_error_backward<double>(diff, d_logp, d_mu);
  std::vector<double> grad(static_cast<std::size_t>(p.parameter_count()));
  p.backward(d_mu, grad);

  // reference chain
  const mat& mu_ref = ref.forward(x);
  std::vector<double> score(2 * b, 0.0);
  for (index c = 0; c < n; ++c)
    score[static_cast<std::size_t>(c / len)] +=
        -o.alpha * (mu_ref.col(c) - act.col(c)).squaredNorm();
  double total = 0;
  std::vector<double> d_score(2 * b, 0.0);
  const double lam = o.contrastive_bias;
  for (index k = 0; k < b; ++k) {
    const auto i1 = static_cast<std::size_t>(k), i2 = static_cast<std::size_t>(b + k);
    const double u1 = score[i2] - lam * score[i1], u2 = score[i1] - lam * score[i2];
    const auto sp = [](double u) {
      return std::log1p(std::exp(-std::abs(u))) + std::max(-u, 0.0);
    };                                                                   // softplus(-u)
    const auto sg = [](double u) { return 1.0 / (1.0 + std::exp(u)); };  // sigmoid(-u)
    total += w[i1] * (y[i1] * sp(u1) + (1 - y[i1]) * sp(u2));
    const double s = w[i1] / b;
    d_score[i2] += s * (-y[i1] * sg(u1) + (1 - y[i1]) * lam * sg(u2));
    d_score[i1] += s * (y[i1] * lam * sg(u1) - (1 - y[i1]) * sg(u2));
  }
  CHECK(std::abs(value - total / b) <= 1e-12 * std::abs(total / b));
  mat d_mu_ref(4, n);
  for (index c = 0; c < n; ++c)
    d_mu_ref.col(c) =
        -2.0 * o.alpha * d_score[static_cast<std::size_t>(c / len)] * (mu_ref.col(c) - act.col(c));
  CHECK(rel_err(d_mu, d_mu_ref) < 1e-12);
  check_blocks(split(p, grad), ref.backward(x, d_mu_ref));
}

#ifdef _OPENMP
TEST_CASE("the forward pass does not depend on the thread count; drawn masks neither") {
  plare::rng g(35);
  plare::mlp_policy<float> p(config(0.25), g);
  const plare::matrix<float> x = random_matrix(35, columns, g).cast<float>();
  Eigen::setNbThreads(1);
  plare::rng d1(9);
  const plare::matrix<float> y1 = p.forward_train(x, d1);
  Eigen::setNbThreads(2);
  plare::rng d2(9);
  const plare::matrix<float> y2 = p.forward_train(x, d2);
  CHECK(y1 == y2);
}
#endif

// The products of nn/gemm.hpp on this build's backend (Eigen, or the CBLAS of PLARE_GEMM in the
// OpenMP build) against a plain triple loop, on the operand kinds mlp_policy passes: blocks of
// a larger matrix (leading dimension > rows), maps, float and double, inside a parallel region
// and outside one, and the empty and K = 0 cases.
namespace {
template <class S>
plare::matrix<S> naive_product(const plare::matrix<S>& a, const plare::matrix<S>& b) {
  plare::matrix<S> c = plare::matrix<S>::Zero(a.rows(), b.cols());
  for (index j = 0; j < b.cols(); ++j)
    for (index k = 0; k < a.cols(); ++k)
      for (index i = 0; i < a.rows(); ++i) c(i, j) += a(i, k) * b(k, j);
  return c;
}

template <class S>
void check_products(double tol) {
  plare::rng g(77);
  const auto rnd = [&](index r, index c) -> plare::matrix<S> {
    return random_matrix(r, c, g).template cast<S>();
  };
  // parents larger than the operands: every operand is a block with a leading dimension of its
  // own, as mlp_policy's tiles and row slices are
  const plare::matrix<S> pa = rnd(40, 30), pb = rnd(35, 50);
  const auto a = pa.block(3, 2, 17, 23);  // 17 x 23, ld 40
  const auto b = pb.block(5, 7, 23, 19);  // 23 x 19, ld 35
  plare::matrix<S> pc = plare::matrix<S>::Constant(30, 40, S(9));
  auto c = pc.block(4, 6, 17, 19);
  const plare::matrix<S> ae = a, be = b;
  const plare::matrix<S> want = naive_product<S>(ae, be);
  const auto err = [](const plare::matrix<S>& x, const plare::matrix<S>& y) {
    return rel_err(x.template cast<double>(), y.template cast<double>());
  };
  plare::detail::gemm_nn(c, a, b);
  CHECK(err(c, want) < tol);
  CHECK(pc(3, 6) == S(9));  // nothing outside the block is written
  CHECK(pc(21, 6) == S(9));
  // c = a^T b with a stored transposed, c = a b^T with b stored transposed
  const plare::matrix<S> pat = rnd(30, 45), pbt = rnd(25, 40);
  const auto at = pat.block(1, 1, 23, 17);  // a^T is 17 x 23
  const auto bt = pbt.block(2, 3, 19, 23);  // b^T is 23 x 19
  const plare::matrix<S> ate = at, bte = bt;
  const plare::matrix<S> want_tn = naive_product<S>(plare::matrix<S>(ate.transpose()), be);
  const plare::matrix<S> want_nt = naive_product<S>(ae, plare::matrix<S>(bte.transpose()));
  plare::matrix<S> c2(17, 19);
  plare::detail::gemm_tn(c2, at, b);
  CHECK(err(c2, want_tn) < tol);
  plare::detail::gemm_nt(c2, a, bt);
  CHECK(err(c2, want_nt) < tol);
  // inside plare's parallel region: each thread one product on its own columns
  plare::matrix<S> c3(17, 19);
  plare::detail::parallel_ranges(19, [&](index lo, index hi) {
    plare::detail::gemm_nn(c3.middleCols(lo, hi - lo), a, b.middleCols(lo, hi - lo));
  });
  CHECK(err(c3, want) < tol);
  // K = 0 gives zeros; an empty output is a no-op
  const plare::matrix<S> a0(17, 0), b0(0, 19);
  plare::matrix<S> z = plare::matrix<S>::Constant(17, 19, S(5));
  plare::detail::gemm_nn(z, a0, b0);
  CHECK(z.cwiseAbs().maxCoeff() == S(0));
  plare::matrix<S> e(0, 19);
  plare::detail::gemm_nn(e, plare::matrix<S>(0, 23), be);
  CHECK(e.size() == 0);
}
}  // namespace

TEST_CASE_FIXTURE(threads_fixture, "the GEMM backend's products equal a triple loop") {
  INFO("backend: " << plare::gemm_backend());
  check_products<double>(1e-13);
  check_products<float>(1e-5);
#ifdef _OPENMP
  // CI names the backend it installed for the OpenMP build (plare_fast_flags), so a backend
  // CMake did not find, or a silent fall-back to Eigen at run time, fails there
  if (const char* want = std::getenv("PLARE_TEST_EXPECT_GEMM"))
    CHECK(plare::gemm_backend().rfind(want, 0) == 0);
#endif
}

// ---- bf16 mixed precision (issue 17) ----

TEST_CASE("bf16 rounding: nearest, ties to even, NaN kept; the vector path equals the scalar one") {
  using plare::detail::bf16;
  using plare::detail::from_bf16;
  using plare::detail::to_bf16;
  CHECK(to_bf16(1.0f) == 0x3f80);
  CHECK(to_bf16(-2.0f) == 0xc000);
  // 1 + 2^-8 lies halfway between 1 and 1 + 2^-7: ties go to the even mantissa (1)
  CHECK(to_bf16(1.0f + 0x1p-8f) == 0x3f80);
  // 1 + 3 * 2^-8 lies halfway between 1 + 2^-7 and 1 + 2^-6: ties go to 1 + 2^-6
  CHECK(to_bf16(1.0f + 3 * 0x1p-8f) == 0x3f82);
  CHECK(to_bf16(1.0f + 0x1p-8f + 0x1p-20f) == 0x3f81);  // above the tie: up
  CHECK(std::isnan(from_bf16(to_bf16(std::nanf("")))));
  CHECK(to_bf16(std::numeric_limits<float>::max()) == 0x7f80);  // rounds up to infinity
  plare::rng g(41);
  std::vector<float> in(1000);
  for (auto& v : in) v = static_cast<float>(100 * plare::normal(g));
  std::vector<bf16> vec(in.size());
  plare::detail::to_bf16(in.data(), vec.data(), static_cast<plare::index>(in.size()));
  double worst = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    CAPTURE(i);
    REQUIRE(vec[i] == to_bf16(in[i]));
    worst = std::max(worst, std::abs(double(from_bf16(vec[i])) - in[i]) / std::abs(in[i]));
  }
  CHECK(worst <= 0x1p-8);  // half a step of 2^-7
  CHECK(worst > 0x1p-10);  // and it did round
}

namespace {
/// A bf16 matrix with its float value, stored r x c with leading dimension ld >= r.
struct bf16_operand {
  std::vector<plare::detail::bf16> bits;
  mat value;  ///< the r x c matrix the bits hold, in double
  index ld;
  bf16_operand(index r, index c, index ld_, plare::rng& g) : bits(ld_ * c), value(r, c), ld(ld_) {
    for (index j = 0; j < c; ++j)
      for (index i = 0; i < ld; ++i) {
        const auto b = plare::detail::to_bf16(static_cast<float>(plare::normal(g)));
        bits[static_cast<std::size_t>(j * ld + i)] = b;
        if (i < r) value(i, j) = plare::detail::from_bf16(b);
      }
  }
};
}  // namespace

TEST_CASE_FIXTURE(threads_fixture, "bf16 products equal double sums of the rounded operands") {
  INFO("bf16 products: " << plare::bf16_backend());
  plare::rng g(42);
  // odd shapes and leading dimensions beyond the rows, as mlp_policy's row slices have
  const index m = 37, n = 29, k = 301;
  const bf16_operand a(m, k, m + 3, g), at(k, m, k + 5, g), b(k, n, k + 2, g), bt(n, k, n + 7, g);
  auto run = [&](bool ta, bool tb) {
    std::vector<float> c(static_cast<std::size_t>((m + 4) * n), 9.0f);
    const bf16_operand& A = ta ? at : a;
    const bf16_operand& B = tb ? bt : b;
    plare::detail::gemm_bf16(ta, tb, m, n, k, A.bits.data(), A.ld, B.bits.data(), B.ld, c.data(),
                             m + 4);
    const mat want =
        (ta ? mat(A.value.transpose()) : A.value) * (tb ? mat(B.value.transpose()) : B.value);
    mat got(m, n);
    for (index j = 0; j < n; ++j)
      for (index i = 0; i < m; ++i) {
        got(i, j) = c[static_cast<std::size_t>(j * (m + 4) + i)];
        if (i < 4) CHECK(c[static_cast<std::size_t>(j * (m + 4) + m + i)] == 9.0f);
      }
    return rel_err(got, want);
  };
  CHECK(run(false, false) < 1e-5);
  CHECK(run(true, false) < 1e-5);
  CHECK(run(false, true) < 1e-5);
}

TEST_CASE_FIXTURE(threads_fixture,
                  "bf16 training passes: within bf16's rounding of the double reference") {
  for (double p_drop : {0.0, 0.25}) {
    CAPTURE(p_drop);
    INFO("bf16 products: " << plare::bf16_backend());
    plare::rng g(43);
    plare::mlp_config cfg = config(p_drop);
    plare::mlp_policy<double> pd(cfg, g);
    for (auto& v : pd.parameters()) v += 0.05 * plare::normal(g);
    cfg.precision = plare::compute_precision::bf16;
    plare::rng unused(1);
    plare::mlp_policy<float> pf(cfg, unused);
    for (std::size_t i = 0; i < pd.parameters().size(); ++i)
      pf.parameters()[i] = static_cast<float>(pd.parameters()[i]);
    const mat x = random_matrix(35, columns, g);
    const mat d_out = random_matrix(4, columns, g);
    pf.prepare(columns);
    reference ref{pd, {}, {}, {}};
    if (p_drop > 0)
      for (auto& m : pf.masks()) {
        for (index i = 0; i < m.size(); ++i)
          m.data()[i] = plare::uniform01(g) < p_drop ? 0.0f : static_cast<float>(1 / (1 - p_drop));
        ref.masks.push_back(m.cast<double>());
      }
    const plare::matrix<float> xf = x.cast<float>();
    const mat y = pf.forward_fixed_masks(xf).cast<double>();
    std::vector<float> grad(static_cast<std::size_t>(pf.parameter_count()));
    pf.backward(d_out.cast<float>(), grad);
    const std::vector<double> gd(grad.begin(), grad.end());
    const auto got = split(pd, gd);
    // 1. the same roundings in double: only the order and precision of the sums differ
    ref.bf16 = true;
    CHECK(rel_err(y, ref.forward(x)) < 1e-5);
    const auto same = ref.backward(x, d_out);
    for (std::size_t i = 0; i < got.size(); ++i) {
      CAPTURE(i);
      CHECK(rel_err(got[i], same[i]) < 1e-4);
    }
    // 2. against the double reference without rounding. bf16 keeps 8 significant bits (a
    // relative step of 2^-8 per rounding), which alone would move the gradient by under 1 %.
    // But a pre-activation within that of 0 can flip its ReLU, and a flipped ReLU passes (or
    // stops) a whole backward signal: with a fraction f of flips the backward signals' norm-wise
    // error is about sqrt(f), some 4-8 % here for f of a few tenths of a percent. Stated
    // tolerance: per block ||got - want|| / ||want|| < 0.15 for the gradient (measured up to
    // 0.078 on 2026-12-24, the message below), < 0.01 for the means (0.0042), and a cosine of
    // the whole gradient above 0.995 (0.9990). A float run of the same passes is under 1e-5,
    // so the lower bounds say the rounding happened.
    ref.bf16 = false;
    const double y_err = (y - ref.forward(x)).norm() / ref.y.norm();
    const auto want = ref.backward(x, d_out);
    CHECK(y_err < 1e-2);
    CHECK(y_err > 1e-4);
    double worst = 0, dot = 0, n_got = 0, n_want = 0;
    for (std::size_t i = 0; i < got.size(); ++i) {
      CAPTURE(i);
      const double e = (got[i] - want[i]).norm() / want[i].norm();
      CHECK(e < 0.15);
      worst = std::max(worst, e);
      dot += got[i].cwiseProduct(want[i]).sum();
      n_got += got[i].squaredNorm();
      n_want += want[i].squaredNorm();
    }
    const double cosine = dot / std::sqrt(n_got * n_want);
    CHECK(worst > 1e-4);
    CHECK(cosine > 0.995);
    MESSAGE("bf16 against double: means " << y_err << ", worst gradient block " << worst
                                          << ", cosine " << cosine);
  }
}

TEST_CASE("bf16 is refused for a double policy, naming the option") {
  plare::mlp_config cfg = config(0.0);
  cfg.precision = plare::compute_precision::bf16;
  plare::rng g(1);
  try {
    plare::mlp_policy<double> p(cfg, g);
    FAIL("constructed");
  } catch (const plare::usage_error& e) {
    CHECK(std::string(e.what()).find("precision") != std::string::npos);
    CHECK(std::string(e.what()).find("double") != std::string::npos);
  }
  CHECK(plare::parse_precision("bf16") == plare::compute_precision::bf16);
  CHECK(plare::parse_precision("fp32") == plare::compute_precision::fp32);
  CHECK_THROWS_WITH_AS(plare::parse_precision("fp16"), doctest::Contains("fp16"),
                       plare::usage_error);
}

TEST_CASE_FIXTURE(threads_fixture,
                  "bf16 with masks drawn in the pass == bf16 with those masks fixed, bit for bit") {
  plare::rng g(44);
  plare::mlp_config cfg = config(0.25);
  cfg.precision = plare::compute_precision::bf16;
  plare::mlp_policy<float> p(cfg, g);
  for (auto& v : p.parameters()) v += 0.05f * static_cast<float>(plare::normal(g));
  const plare::matrix<float> x = random_matrix(35, columns, g).cast<float>();
  const plare::matrix<float> d_out = random_matrix(4, columns, g).cast<float>();
  plare::rng d(5);
  const plare::matrix<float> y = p.forward_train(x, d);
  std::vector<float> grad(static_cast<std::size_t>(p.parameter_count())), fixed(grad.size());
  p.backward(d_out, grad);
  (void)p.masks();  // written out; forward_fixed_masks reads them
  CHECK(p.forward_fixed_masks(x) == y);
  p.backward(d_out, fixed);
  CHECK(fixed == grad);
  // one thread: the same tiles, so the same means (the weight gradients' products are split
  // by thread count, and a library may sum a split product in another order, as in float)
  Eigen::setNbThreads(1);
  plare::rng d1(5);
  CHECK(p.forward_train(x, d1) == y);
  Eigen::setNbThreads(2);
}

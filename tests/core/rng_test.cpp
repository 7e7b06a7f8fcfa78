// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cmath>
#include <plare/core/rng.hpp>
#include <random>

TEST_CASE("rng is a uniform random bit generator and deterministic") {
  static_assert(std::uniform_random_bit_generator<plare::rng>);
  plare::rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) {
    const auto x = a();
    CHECK(x == b());
    (void)c();
  }
  CHECK(a == b);
  CHECK_FALSE(a == c);
}

TEST_CASE("rng state round-trips") {
  plare::rng a(7);
  for (int i = 0; i < 10; ++i) (void)a();
  plare::rng b;
  b.set_state(a.state());
  for (int i = 0; i < 10; ++i) CHECK(a() == b());
}

TEST_CASE("streams are independent of use order and distinct") {
  auto s1 = plare::rng::stream(5, 1);
  auto s1b = plare::rng::stream(5, 1);
  auto s2 = plare::rng::stream(5, 2);
  auto s1other = plare::rng::stream(6, 1);
  const auto v = s1();
  CHECK(v == s1b());
  CHECK(v != s2());
  CHECK(v != s1other());
}

TEST_CASE("distributions have the right moments") {
  plare::rng g(1);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  std::uint64_t counts[7] = {};
  for (int i = 0; i < n; ++i) {
    const double u = plare::uniform01(g);
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    su += u;
    const double z = plare::normal(g);
    sn += z;
    sn2 += z * z;
    counts[plare::uniform_index(g, 7)]++;
  }
  CHECK(su / n == doctest::Approx(0.5).epsilon(0.01));
  CHECK(std::abs(sn / n) < 0.01);
  CHECK(sn2 / n == doctest::Approx(1.0).epsilon(0.02));
  for (auto c : counts) CHECK(static_cast<double>(c) / n == doctest::Approx(1.0 / 7).epsilon(0.03));
}

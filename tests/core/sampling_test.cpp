// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <map>
#include <plare/core/sampling.hpp>

#include "test_util.hpp"

TEST_CASE("sampled segments stay inside their episodes, proportional to valid starts") {
  auto ds = plare_test::ramp_dataset({10, 40, 3, 20});
  plare::rng g(3);
  const plare::index L = 8;
  auto segs = plare::sample_segments(ds, 40000, L, g);
  std::map<plare::index, int> per_episode;
  for (const auto& s : segs) {
    REQUIRE(s.length == L);
    REQUIRE(s.start >= 0);
    REQUIRE(s.start + L <= ds.episode(s.episode).length);
    per_episode[s.episode]++;
  }
  // valid starts: 3, 33, 0, 13 of 49
  CHECK(per_episode.count(2) == 0);
  CHECK(per_episode[0] / 40000.0 == doctest::Approx(3.0 / 49).epsilon(0.05));
  CHECK(per_episode[1] / 40000.0 == doctest::Approx(33.0 / 49).epsilon(0.02));
  CHECK(per_episode[3] / 40000.0 == doctest::Approx(13.0 / 49).epsilon(0.04));
  // starts uniform within an episode: episode 0 has starts 0, 1, 2
  std::map<plare::index, int> starts;
  for (const auto& s : segs)
    if (s.episode == 0) starts[s.start]++;
  for (auto& [k, v] : starts)
    CHECK(v / static_cast<double>(per_episode[0]) == doctest::Approx(1.0 / 3).epsilon(0.1));
}

TEST_CASE("sampling is deterministic given the seed") {
  auto ds = plare_test::ramp_dataset({30, 30});
  plare::rng a(9), b(9);
  CHECK(plare::sample_uniform_pairs(ds, 100, 5, a) == plare::sample_uniform_pairs(ds, 100, 5, b));
}

TEST_CASE("segments longer than every episode give a clear error") {
  auto ds = plare_test::ramp_dataset({10, 12});
  plare::rng g(1);
  CHECK_THROWS_WITH_AS(
      plare::sample_segments(ds, 4, 64, g),
      doctest::Contains("segments of 64 steps do not fit in any episode (longest has 12 steps)"),
      plare::config_error);
}

TEST_CASE("CPL's fixed layout pairs segment i with i + N") {
  auto ds = plare_test::ramp_dataset({50, 50});
  plare::rng g(2);
  auto segs = plare::sample_segments(ds, 10, 4, g);
  auto pairs = plare::cpl_fixed_pairs(segs);
  REQUIRE(pairs.size() == 5);
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(pairs[i].first == segs[i]);
    CHECK(pairs[i].second == segs[i + 5]);
  }
  segs.pop_back();
  CHECK_THROWS_AS(plare::cpl_fixed_pairs(segs), plare::config_error);
}

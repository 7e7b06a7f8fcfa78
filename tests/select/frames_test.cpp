// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/select/frames.hpp>

using v = std::vector<plare::index>;

TEST_CASE("PLARE's frames are t = 0, 36, 63 for L = 64") {
  CHECK(plare::uniform_frames(8).select(64) == v{0, 9, 18, 27, 36, 45, 54, 63});
  CHECK(plare::plare_frames().select(64) == v{0, 36, 63});
  CHECK(plare::plare_frames().name() == "subset(uniform(8);0,4,7)");
}

TEST_CASE("frame selectors follow numpy linspace truncation and stay in range") {
  CHECK(plare::uniform_frames(3).select(64) == v{0, 31, 63});
  CHECK(plare::uniform_frames(4).select(10) == v{0, 3, 6, 9});
  CHECK(plare::first_middle_last().select(64) == v{0, 31, 63});
  CHECK(plare::first_middle_last().select(1) == v{0});
  CHECK(plare::all_frames().select(4) == v{0, 1, 2, 3});
  CHECK(plare::given_frames({5, 1}).select(8) == v{1, 5});
  CHECK(plare::uniform_frames(5).select(3) == v{0, 1, 2});  // duplicates removed
  for (plare::index L = 1; L < 130; ++L) {
    for (const auto& f : {plare::uniform_frames(8).select(L), plare::plare_frames().select(L)}) {
      REQUIRE(!f.empty());
      CHECK(f.front() == 0);
      CHECK(f.back() == L - 1);
      for (std::size_t i = 1; i < f.size(); ++i) CHECK(f[i] > f[i - 1]);
    }
  }
}

TEST_CASE("frame selector errors name the option") {
  CHECK_THROWS_WITH_AS(plare::given_frames({3, 70}).select(64),
                       doctest::Contains("frame 70 is outside a segment of 64 steps"),
                       plare::config_error);
  CHECK_THROWS_AS(plare::uniform_frames(0), plare::config_error);
  CHECK_THROWS_AS(plare::all_frames().select(0), plare::config_error);
  CHECK_THROWS_WITH_AS(
      (plare::subset_frames<plare::uniform_frames>(plare::uniform_frames(3), {0, 5}).select(64)),
      doctest::Contains("subset position 5 is outside the 3 frames"), plare::config_error);
}

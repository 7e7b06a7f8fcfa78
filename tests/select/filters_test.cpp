// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/filter/label_filters.hpp>

namespace {
plare::preference_dataset three_labels() {
  plare::preference_dataset p;
  p.records.push_back({{{0, 0, 4}, {1, 0, 4}}, plare::label::first(), "t", ""});
  p.records.push_back({{{0, 1, 4}, {1, 1, 4}}, plare::label::equal(), "t", ""});
  p.records.push_back({{{0, 2, 4}, {1, 2, 4}}, plare::label::second(), "t", ""});
  return p;
}
}  // namespace

TEST_CASE("labels follow CPL's y convention") {
  CHECK(plare::label::first().y() == 0.0);
  CHECK(plare::label::second().y() == 1.0);
  CHECK(plare::label::equal().y() == 0.5);
  CHECK(plare::label::from_code(-1, "f").is_equal());
  CHECK_THROWS_AS(plare::label::from_code(2, "f"), plare::format_error);
  CHECK_FALSE(plare::teacher_result::failure("HTTP 503").ok());
}

TEST_CASE("ignore_equal keeps equal pairs with weight 0 (PLARE)") {
  auto t = plare::make_training_pairs(three_labels(), plare::ignore_equal{});
  REQUIRE(t.size() == 3);
  CHECK(t[0].y == 0.0);
  CHECK(t[0].weight == 1.0);
  CHECK(t[1].weight == 0.0);  // stays in the batch, and in the mean's denominator
  CHECK(t[2].y == 1.0);
}

TEST_CASE("drop_equal removes equal pairs; soft_equal gives y = 0.5 with weight 1") {
  auto d = plare::make_training_pairs(three_labels(), plare::drop_equal{});
  REQUIRE(d.size() == 2);
  CHECK(d[0].pair.first.start == 0);
  CHECK(d[1].pair.first.start == 2);
  auto s = plare::make_training_pairs(three_labels(), plare::soft_equal{});
  REQUIRE(s.size() == 3);
  CHECK(s[1].y == 0.5);
  CHECK(s[1].weight == 1.0);
}

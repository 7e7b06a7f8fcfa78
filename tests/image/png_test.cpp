// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cstdio>
#include <plare/image/png.hpp>
#include <string>

TEST_CASE("png: encode then decode gives the same pixels, top row first") {
  plare::rgb_image img(7, 5);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      auto* p = img.at(x, y);
      p[0] = static_cast<std::uint8_t>(30 * x);
      p[1] = static_cast<std::uint8_t>(40 * y);
      p[2] = static_cast<std::uint8_t>(x * y);
    }
  const auto bytes = plare::image::encode_png(img);
  REQUIRE(bytes.size() > 8);
  CHECK(bytes[1] == 'P');
  CHECK(bytes[2] == 'N');
  CHECK(bytes[3] == 'G');
  const auto back = plare::image::decode_png(bytes);
  CHECK(back.width == 7);
  CHECK(back.height == 5);
  CHECK(back.pixels == img.pixels);
}

TEST_CASE("png: files round-trip; garbage and inconsistent images are rejected with their name") {
  plare::rgb_image img(3, 2, 200);
  img.at(2, 1)[0] = 7;
  const std::string path = std::string(PLARE_TEST_BINARY_DIR) + "/png_test_roundtrip.png";
  plare::image::write_png(path, img);
  CHECK(plare::image::read_png(path).pixels == img.pixels);
  std::remove(path.c_str());

  const std::vector<std::uint8_t> junk = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  CHECK_THROWS_WITH_AS(plare::image::decode_png(junk, "junk.png"), doctest::Contains("junk.png"),
                       plare::format_error);
  CHECK_THROWS_AS(plare::image::read_png(path + ".missing"), plare::format_error);
  plare::rgb_image bad;
  bad.width = 4;
  bad.height = 4;
  CHECK_THROWS_AS(plare::image::encode_png(bad), plare::config_error);
}

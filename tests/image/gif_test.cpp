// SPDX-License-Identifier: MIT
// The GIF encoder against an independent decoder (stb_image's, from Debian's libstb).
#include <doctest/doctest.h>
#include <stb_image.h>

#include <cstdlib>
#include <plare/core/rng.hpp>
#include <plare/image/gif.hpp>
#include <string>
#include <vector>

namespace {

struct decoded_gif {
  int width = 0, height = 0, frames = 0;
  std::vector<std::uint8_t> rgb;  // frames * height * width * 3
  std::vector<int> delays_ms;
};

decoded_gif decode(const std::vector<std::uint8_t>& bytes) {
  decoded_gif g;
  int* delays = nullptr;
  int comp = 0;
  unsigned char* px = stbi_load_gif_from_memory(bytes.data(), static_cast<int>(bytes.size()),
                                                &delays, &g.width, &g.height, &g.frames, &comp, 3);
  REQUIRE_MESSAGE(px != nullptr, "stb could not decode the GIF: ", stbi_failure_reason());
  g.rgb.assign(px, px + static_cast<std::size_t>(g.frames) * static_cast<std::size_t>(g.width) *
                            static_cast<std::size_t>(g.height) * 3);
  if (delays) g.delays_ms.assign(delays, delays + g.frames);
  stbi_image_free(px);
  std::free(delays);
  return g;
}

std::vector<std::uint8_t> frame_of(const decoded_gif& g, int f) {
  const std::size_t n = static_cast<std::size_t>(g.width) * static_cast<std::size_t>(g.height) * 3;
  return {g.rgb.begin() + static_cast<std::ptrdiff_t>(n * static_cast<std::size_t>(f)),
          g.rgb.begin() + static_cast<std::ptrdiff_t>(n * static_cast<std::size_t>(f + 1))};
}

/// An image whose pixels take `colours` distinct values drawn at random (seeded).
plare::rgb_image random_image(int w, int h, int colours, plare::rng& g) {
  std::vector<plare::image::gif_colour> pal;
  for (int i = 0; i < colours; ++i)
    pal.push_back({static_cast<std::uint8_t>(g() & 0xFF), static_cast<std::uint8_t>(g() & 0xFF),
                   static_cast<std::uint8_t>(g() & 0xFF)});
  plare::rgb_image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const auto& c = pal[static_cast<std::size_t>(g() % static_cast<std::uint64_t>(colours))];
      std::copy(c.begin(), c.end(), img.at(x, y));
    }
  return img;
}

/// A strict reading of one-frame GIF bytes' LZW stream (stb's decoder forgives an end code of
/// the wrong width): the stream starts with a clear code, ends with the end code, read at the
/// width a decoder has then reached, right after the last pixel, and only zero padding follows.
/// Returns the indices.
std::vector<std::uint8_t> strict_lzw(const std::vector<std::uint8_t>& gif, std::size_t pixels) {
  std::size_t at = 13 + 256 * 3;  // header, screen descriptor, global colour table
  while (gif.at(at) == 0x21) {    // extensions
    at += 2;
    while (gif.at(at) != 0) at += gif[at] + 1u;
    ++at;
  }
  REQUIRE(gif.at(at) == 0x2C);
  at += 10;
  REQUIRE(gif.at(at) == 8);  // minimum code size
  ++at;
  std::vector<std::uint8_t> data;
  while (gif.at(at) != 0) {
    data.insert(data.end(), gif.begin() + static_cast<std::ptrdiff_t>(at + 1),
                gif.begin() + static_cast<std::ptrdiff_t>(at + 1 + gif[at]));
    at += gif[at] + 1u;
  }
  std::size_t bit = 0;
  auto read = [&](int width) {
    std::uint32_t c = 0;
    for (int i = 0; i < width; ++i, ++bit) {
      REQUIRE(bit / 8 < data.size());
      c |= static_cast<std::uint32_t>((data[bit / 8] >> (bit % 8)) & 1u) << i;
    }
    return c;
  };
  std::vector<std::vector<std::uint8_t>> table;
  auto reset = [&] {
    table.assign(258, {});
    for (int i = 0; i < 256; ++i)
      table[static_cast<std::size_t>(i)] = {static_cast<std::uint8_t>(i)};
  };
  std::vector<std::uint8_t> out;
  int width = 9;
  std::int64_t old = -1;
  REQUIRE(read(width) == 256);
  reset();
  for (;;) {
    const std::uint32_t c = read(width);
    if (c == 256) {
      reset();
      width = 9;
      old = -1;
      continue;
    }
    if (c == 257) break;
    REQUIRE_MESSAGE(out.size() < pixels, "codes after the last pixel");
    std::vector<std::uint8_t> s;
    if (c < table.size()) {
      s = table[c];
    } else {
      REQUIRE(c == table.size());
      REQUIRE(old >= 0);
      s = table[static_cast<std::size_t>(old)];
      s.push_back(s.front());
    }
    if (old >= 0 && table.size() < 4096) {
      auto e = table[static_cast<std::size_t>(old)];
      e.push_back(s.front());
      table.push_back(e);
      if (table.size() == (1u << width) && width < 12) ++width;
    }
    out.insert(out.end(), s.begin(), s.end());
    old = c;
  }
  CHECK(out.size() == pixels);
  CHECK((data.size() * 8 - bit) < 8);  // nothing but the last byte's padding
  for (; bit < data.size() * 8; ++bit) CHECK(((data[bit / 8] >> (bit % 8)) & 1u) == 0);
  return out;
}

}  // namespace

TEST_CASE("gif: a known three-frame animation round-trips exactly, with its delays") {
  // 10 x 5 x 3 = 150 distinct colours over the frames: the median-cut palette holds them all
  std::vector<plare::image::gif_frame> frames;
  for (int f = 0; f < 3; ++f) {
    plare::rgb_image img(37, 23);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        auto* p = img.at(x, y);
        p[0] = static_cast<std::uint8_t>(((x + f) % 10) * 25);
        p[1] = static_cast<std::uint8_t>((y % 5) * 60);
        p[2] = static_cast<std::uint8_t>(f * 100);
      }
    frames.push_back({img, 5 + 10 * f});
  }
  const auto bytes = plare::image::encode_gif(std::span<const plare::image::gif_frame>(frames));
  REQUIRE(bytes.size() > 13);
  CHECK(std::string(bytes.begin(), bytes.begin() + 6) == "GIF89a");
  CHECK(bytes.back() == 0x3B);
  const auto g = decode(bytes);
  CHECK(g.width == 37);
  CHECK(g.height == 23);
  REQUIRE(g.frames == 3);
  for (int f = 0; f < 3; ++f)
    CHECK(frame_of(g, f) == frames[static_cast<std::size_t>(f)].image.pixels);
  CHECK(g.delays_ms == std::vector<int>{50, 150, 250});  // stb reports milliseconds
}

TEST_CASE("gif: LZW survives table resets and every code width (random 256-colour images)") {
  plare::rng g(7);
  // 1x1 and 2x1: the end code right after the clear; 300x200 random indices fill the 4096-entry
  // table many times over; the odd sizes end at assorted code widths
  for (auto [w, h] : std::vector<std::pair<int, int>>{
           {1, 1}, {2, 1}, {3, 3}, {17, 31}, {64, 64}, {255, 3}, {300, 200}, {513, 7}}) {
    CAPTURE(w);
    CAPTURE(h);
    for (int colours : {2, 16, 256}) {
      CAPTURE(colours);
      const auto img = random_image(w, h, colours, g);
      const auto bytes = plare::image::encode_gif(std::span<const plare::rgb_image>(&img, 1), 10);
      const auto dec = decode(bytes);
      REQUIRE(dec.frames == 1);
      CHECK(frame_of(dec, 0) == img.pixels);
      const auto indices =
          strict_lzw(bytes, static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
      REQUIRE(indices.size() == static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
    }
  }
  // runs of one colour make long strings: the widths grow slowly, the table fills late
  plare::rgb_image flat(400, 300, 90);
  for (int x = 0; x < 400; x += 37) flat.at(x, x % 300)[1] = 200;
  const auto dec =
      decode(plare::image::encode_gif(std::span<const plare::rgb_image>(&flat, 1), 10));
  CHECK(frame_of(dec, 0) == flat.pixels);
}

TEST_CASE("gif: the end code's width when the last entry fills a width (511, 1023, 2047)") {
  // indices whose adjacent pairs are all distinct make one code per pixel, so N pixels end
  // with code 256 + N as the last entry: N = 255, 767, 1791 end exactly at 2^k - 1, where the
  // decoder widens before it reads the end code
  for (int n : {254, 255, 256, 766, 767, 768, 1790, 1791, 1792}) {
    CAPTURE(n);
    plare::rgb_image img(n, 1);
    for (int i = 0; i < n; ++i) {
      const int d = 1 + 2 * (i / 256);  // blocks of i * d mod 256, d odd: new pairs throughout
      img.at(i, 0)[2] = static_cast<std::uint8_t>((i % 256) * d % 256);
    }
    const auto bytes = plare::image::encode_gif(std::span<const plare::rgb_image>(&img, 1), 10);
    const auto indices = strict_lzw(bytes, static_cast<std::size_t>(n));
    REQUIRE(indices.size() == static_cast<std::size_t>(n));
    CHECK(frame_of(decode(bytes), 0) == img.pixels);
  }
}

TEST_CASE("gif: more than 256 colours are approximated by median cut or the fixed cube") {
  plare::rgb_image img(64, 64);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      auto* p = img.at(x, y);
      p[0] = static_cast<std::uint8_t>(4 * x);
      p[1] = static_cast<std::uint8_t>(4 * y);
      p[2] = static_cast<std::uint8_t>(2 * (x + y));
    }
  auto max_error = [&](plare::image::gif_palette palette) {
    plare::image::gif_options o;
    o.palette = palette;
    const auto dec =
        decode(plare::image::encode_gif(std::span<const plare::rgb_image>(&img, 1), 10, o));
    int worst = 0;
    for (std::size_t i = 0; i < img.pixels.size(); ++i)
      worst = std::max(worst, std::abs(int{dec.rgb[i]} - int{img.pixels[i]}));
    return worst;
  };
  const auto palette = plare::image::median_cut_palette(std::span<const plare::rgb_image>(&img, 1));
  CHECK(palette.size() == 256);
  // 4096 colours in 256 boxes: each box spans a few levels per channel
  CHECK(max_error(plare::image::gif_palette::median_cut) <= 24);
  CHECK(max_error(plare::image::gif_palette::median_cut) > 0);  // it is an approximation
  // the cube's steps are 51 (red, blue) and 42.5 (green): at most half a step off
  CHECK(max_error(plare::image::gif_palette::fixed) <= 26);
  CHECK(plare::image::fixed_gif_palette().size() == 252);
}

TEST_CASE("gif: no frames, frames of different sizes and bad delays are refused") {
  std::vector<plare::image::gif_frame> none;
  CHECK_THROWS_WITH_AS(plare::image::encode_gif(std::span<const plare::image::gif_frame>(none)),
                       doctest::Contains("at least one frame"), plare::usage_error);
  std::vector<plare::image::gif_frame> mixed{{plare::rgb_image(4, 4), 10},
                                             {plare::rgb_image(4, 5), 10}};
  CHECK_THROWS_WITH_AS(plare::image::encode_gif(std::span<const plare::image::gif_frame>(mixed)),
                       doctest::Contains("frame 1 is 4x5"), plare::usage_error);
  std::vector<plare::image::gif_frame> slow{{plare::rgb_image(4, 4), 70000}};
  CHECK_THROWS_WITH_AS(plare::image::encode_gif(std::span<const plare::image::gif_frame>(slow)),
                       doctest::Contains("70000"), plare::usage_error);
}

// SPDX-License-Identifier: MIT
/// @file image/png.hpp
/// @brief PNG encode and decode of `plare::rgb_image` through Debian's libstb (the stb
///        implementations are compiled into libstb; plare defines no STB_*_IMPLEMENTATION).
#pragma once

#if !defined(PLARE_HAS_IMAGE)
#error "plare/image/png.hpp needs the plare::image CMake target (it defines PLARE_HAS_IMAGE)"
#endif

#include <stb_image.h>
#include <stb_image_write.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "plare/config.hpp"
#include "plare/core/error.hpp"
#include "plare/core/image.hpp"

PLARE_BEGIN_NAMESPACE
namespace image {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

namespace detail {
inline void check_image(const rgb_image& img, const std::string& where) {
  if (img.width <= 0 || img.height <= 0 ||
      img.pixels.size() !=
          static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 3)
    throw usage_error("image", where + ": " + std::to_string(img.width) + "x" +
                                   std::to_string(img.height) + " image with " +
                                   std::to_string(img.pixels.size()) + " bytes is inconsistent");
}
struct stbi_free_deleter {
  void operator()(unsigned char* p) const noexcept { stbi_image_free(p); }
};
}  // namespace detail

/// PNG bytes of `img` (8-bit RGB, top row first, as PNG stores it).
inline std::vector<std::uint8_t> encode_png(const rgb_image& img) {
  detail::check_image(img, "encode_png");
  std::vector<std::uint8_t> out;
  auto sink = [](void* ctx, void* data, int size) {
    auto* v = static_cast<std::vector<std::uint8_t>*>(ctx);
    const auto* b = static_cast<const std::uint8_t*>(data);
    v->insert(v->end(), b, b + size);
  };
  if (!stbi_write_png_to_func(sink, &out, img.width, img.height, 3, img.pixels.data(),
                              img.width * 3))
    throw error("plare: PNG encoding failed");
  return out;
}

/// Decodes PNG (or any format stb reads) bytes into an RGB image; `name` names the source in
/// errors.
inline rgb_image decode_png(const std::uint8_t* data, std::size_t size,
                            const std::string& name = "PNG data") {
  int w = 0, h = 0, n = 0;
  std::unique_ptr<unsigned char, detail::stbi_free_deleter> px(
      stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &n, 3));
  if (!px)
    throw data_error(name, "", std::string("not a readable image: ") + stbi_failure_reason());
  rgb_image img(w, h);
  std::memcpy(img.pixels.data(), px.get(), img.pixels.size());
  return img;
}
inline rgb_image decode_png(const std::vector<std::uint8_t>& bytes,
                            const std::string& name = "PNG data") {
  return decode_png(bytes.data(), bytes.size(), name);
}

/// Writes `img` as a PNG file.
inline void write_png(const std::string& path, const rgb_image& img) {
  const auto bytes = encode_png(img);
  std::ofstream f(path, std::ios::binary);
  if (!f) throw error(path + ": cannot open for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw error(path + ": write failed");
}

/// Reads a PNG file.
inline rgb_image read_png(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw data_error(path, "", "cannot open for reading");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)),
                                  std::istreambuf_iterator<char>());
  return decode_png(bytes, path);
}

}  // namespace image
PLARE_END_NAMESPACE

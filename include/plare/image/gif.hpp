// SPDX-License-Identifier: MIT
/// @file image/gif.hpp
/// @brief An animated GIF encoder of our own (GIF89a, LZW, one global 256-colour palette,
///        per-frame delay, looping), so `plare video` needs no codec library: Debian's
///        libavcodec carries GPL parts, and a policy video needs no more than GIF gives.
///
/// The palette is either fixed (a 6x7x6 colour cube: no pass over the frames, every video the
/// same colours) or median-cut over the frames' pixels (the usual choice: renders use few hues).
/// An image set with at most 256 distinct colours gets exactly those colours, so such frames
/// round-trip through the encoder bit for bit (the tests rely on it).
#pragma once

#if !defined(PLARE_HAS_IMAGE)
#error "plare/image/gif.hpp needs the plare::image CMake target (it defines PLARE_HAS_IMAGE)"
#endif

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <unordered_map>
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

/// How the 256 colours of a GIF are chosen.
enum class gif_palette {
  median_cut,  ///< adapted to the frames (exact when they have at most 256 colours)
  fixed        ///< a 6x7x6 colour cube (252 colours), the same for every video
};

struct gif_options {
  gif_palette palette = gif_palette::median_cut;
  int loop = 0;  ///< NETSCAPE loop count: 0 loops for ever
  /// Median cut looks at every `sample_stride`-th pixel of each frame (1: all of them).
  int sample_stride = 1;
};

/// One frame and how long it shows, in hundredths of a second (GIF's unit; most viewers treat
/// delays under 2 as 10).
struct gif_frame {
  rgb_image image;
  int delay_cs = 10;
};

using gif_colour = std::array<std::uint8_t, 3>;

namespace detail {

inline std::uint32_t pack_rgb(const std::uint8_t* p) noexcept {
  return (std::uint32_t{p[0]} << 16) | (std::uint32_t{p[1]} << 8) | std::uint32_t{p[2]};
}

/// A box of colours (packed RGB with their pixel counts) that median cut splits.
struct colour_box {
  std::vector<std::pair<std::uint32_t, std::uint64_t>> colours;
  int widest_channel = 0;
  int range = 0;
  std::uint64_t pixels = 0;
  void measure() {
    std::array<int, 3> lo{255, 255, 255}, hi{0, 0, 0};
    pixels = 0;
    for (const auto& [c, n] : colours) {
      for (int ch = 0; ch < 3; ++ch) {
        const int v = static_cast<int>((c >> (16 - 8 * ch)) & 0xFF);
        lo[ch] = std::min(lo[ch], v);
        hi[ch] = std::max(hi[ch], v);
      }
      pixels += n;
    }
    range = -1;
    for (int ch = 0; ch < 3; ++ch)
      if (hi[ch] - lo[ch] > range) {
        range = hi[ch] - lo[ch];
        widest_channel = ch;
      }
  }
  gif_colour mean() const {
    std::array<double, 3> s{0, 0, 0};
    for (const auto& [c, n] : colours)
      for (int ch = 0; ch < 3; ++ch)
        s[static_cast<std::size_t>(ch)] +=
            static_cast<double>((c >> (16 - 8 * ch)) & 0xFF) * static_cast<double>(n);
    gif_colour out{};
    for (std::size_t ch = 0; ch < 3; ++ch)
      out[ch] = static_cast<std::uint8_t>(s[ch] / static_cast<double>(pixels) + 0.5);
    return out;
  }
};

/// Maps colours to palette indices: exact entries first, else the nearest (squared RGB
/// distance), each answer cached.
class palette_map {
 public:
  explicit palette_map(const std::vector<gif_colour>& palette) : palette_(palette) {
    for (std::size_t i = 0; i < palette_.size(); ++i)
      cache_.emplace(pack_rgb(palette_[i].data()), static_cast<std::uint8_t>(i));
  }
  std::uint8_t operator()(const std::uint8_t* p) {
    const auto key = pack_rgb(p);
    if (auto it = cache_.find(key); it != cache_.end()) return it->second;
    int best = 0;
    long best_d = -1;
    for (std::size_t i = 0; i < palette_.size(); ++i) {
      long d = 0;
      for (std::size_t ch = 0; ch < 3; ++ch) {
        const long e = static_cast<long>(p[ch]) - static_cast<long>(palette_[i][ch]);
        d += e * e;
      }
      if (best_d < 0 || d < best_d) {
        best_d = d;
        best = static_cast<int>(i);
      }
    }
    cache_.emplace(key, static_cast<std::uint8_t>(best));
    return static_cast<std::uint8_t>(best);
  }

 private:
  const std::vector<gif_colour>& palette_;
  std::unordered_map<std::uint32_t, std::uint8_t> cache_;
};

/// GIF's variable-width codes, least significant bit first, in sub-blocks of at most 255 bytes.
class lzw_bit_writer {
 public:
  explicit lzw_bit_writer(std::vector<std::uint8_t>& out) : out_(out) {}
  void put(std::uint32_t code, int bits) {
    acc_ |= static_cast<std::uint64_t>(code) << nbits_;
    nbits_ += bits;
    while (nbits_ >= 8) {
      byte(static_cast<std::uint8_t>(acc_ & 0xFF));
      acc_ >>= 8;
      nbits_ -= 8;
    }
  }
  void finish() {
    if (nbits_ > 0) byte(static_cast<std::uint8_t>(acc_ & 0xFF));
    acc_ = 0;
    nbits_ = 0;
    flush_block();
    out_.push_back(0);  // block terminator
  }

 private:
  void byte(std::uint8_t b) {
    block_[block_len_++] = b;
    if (block_len_ == 255) flush_block();
  }
  void flush_block() {
    if (block_len_ == 0) return;
    out_.push_back(static_cast<std::uint8_t>(block_len_));
    out_.insert(out_.end(), block_.begin(), block_.begin() + block_len_);
    block_len_ = 0;
  }
  std::vector<std::uint8_t>& out_;
  std::uint64_t acc_ = 0;
  int nbits_ = 0;
  std::array<std::uint8_t, 255> block_{};
  int block_len_ = 0;
};

/// LZW-compresses 8-bit indices as GIF does (minimum code size 8). The code width grows when the
/// last assigned code reaches 2^width ("early change", what decoders expect); at code 4095 a
/// clear code starts a new table. The end-of-information code is written at the width the
/// decoder will have reached, which is one more when its lagging entry fills the width.
inline void lzw_encode(std::span<const std::uint8_t> indices, std::vector<std::uint8_t>& out) {
  constexpr std::uint32_t min_code_size = 8, clear = 1u << min_code_size, eoi = clear + 1;
  out.push_back(static_cast<std::uint8_t>(min_code_size));
  lzw_bit_writer w(out);
  // next[code * 256 + byte]: the code of string(code) + byte, 0 if not in the table
  std::vector<std::uint16_t> next(4096 * 256, 0);
  int width = static_cast<int>(min_code_size) + 1;
  std::uint32_t max_code = eoi;   // the last code assigned
  std::uint32_t since_clear = 0;  // codes written since the last clear code
  w.put(clear, width);
  if (indices.empty()) {
    w.put(eoi, width);
    w.finish();
    return;
  }
  std::uint32_t cur = indices[0];
  for (std::size_t i = 1; i < indices.size(); ++i) {
    const std::uint8_t b = indices[i];
    const std::uint16_t n = next[cur * 256 + b];
    if (n != 0) {
      cur = n;
      continue;
    }
    w.put(cur, width);
    ++since_clear;
    next[cur * 256 + b] = static_cast<std::uint16_t>(++max_code);
    if (max_code >= (1u << width)) ++width;
    if (max_code == 4095) {
      w.put(clear, width);
      std::fill(next.begin(), next.end(), std::uint16_t{0});
      width = static_cast<int>(min_code_size) + 1;
      max_code = eoi;
      since_clear = 0;
    }
    cur = b;
  }
  w.put(cur, width);
  // the decoder adds its (lagging) entry max_code + 1 after this code unless it is the first
  // since a clear, and widens when that fills the width
  if (since_clear > 0 && max_code + 1 == (1u << width) && width < 12) ++width;
  w.put(eoi, width);
  w.finish();
}

inline void put16(std::vector<std::uint8_t>& out, int v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFF));
  out.push_back(static_cast<std::uint8_t>((v >> 8) & 0xFF));
}

}  // namespace detail

/// The fixed palette: 6 levels of red, 7 of green (the eye's most sensitive channel), 6 of blue.
inline std::vector<gif_colour> fixed_gif_palette() {
  std::vector<gif_colour> p;
  for (int r = 0; r < 6; ++r)
    for (int g = 0; g < 7; ++g)
      for (int b = 0; b < 6; ++b)
        p.push_back({static_cast<std::uint8_t>(r * 255 / 5), static_cast<std::uint8_t>(g * 255 / 6),
                     static_cast<std::uint8_t>(b * 255 / 5)});
  return p;
}

namespace detail {
/// Pixel counts of the colours of `frames`, every `stride`-th pixel.
template <class Frames, class Image>
std::unordered_map<std::uint32_t, std::uint64_t> count_colours(const Frames& frames, Image image,
                                                               int sample_stride) {
  const std::size_t stride = static_cast<std::size_t>(std::max(1, sample_stride));
  std::unordered_map<std::uint32_t, std::uint64_t> counts;
  for (const auto& f : frames) {
    const rgb_image& img = image(f);
    for (std::size_t i = 0; i < img.pixels.size() / 3; i += stride)
      ++counts[pack_rgb(img.pixels.data() + 3 * i)];
  }
  return counts;
}
std::vector<gif_colour> median_cut(const std::unordered_map<std::uint32_t, std::uint64_t>& counts,
                                   int max_colours);
}  // namespace detail

/// At most `max_colours` colours for `frames` by median cut: the box of colours with the widest
/// channel range is split at the pixel-count median of that channel until there are
/// `max_colours` boxes; each box gives its count-weighted mean. With at most `max_colours`
/// distinct colours the palette is exactly those colours.
inline std::vector<gif_colour> median_cut_palette(std::span<const rgb_image> frames,
                                                  int max_colours = 256, int sample_stride = 1) {
  return detail::median_cut(
      detail::count_colours(
          frames, [](const rgb_image& f) -> const rgb_image& { return f; }, sample_stride),
      max_colours);
}

inline std::vector<gif_colour> detail::median_cut(
    const std::unordered_map<std::uint32_t, std::uint64_t>& counts, int max_colours) {
  detail::require(max_colours >= 1 && max_colours <= 256, "max_colours",
                  "must be in [1, 256], got " + std::to_string(max_colours));
  std::vector<gif_colour> palette;
  if (counts.empty()) return {{0, 0, 0}};
  if (counts.size() <= static_cast<std::size_t>(max_colours)) {
    std::vector<std::uint32_t> keys;
    for (const auto& kv : counts) keys.push_back(kv.first);
    std::sort(keys.begin(), keys.end());  // deterministic order
    for (auto k : keys)
      palette.push_back({static_cast<std::uint8_t>(k >> 16), static_cast<std::uint8_t>(k >> 8),
                         static_cast<std::uint8_t>(k)});
    return palette;
  }
  std::vector<detail::colour_box> boxes(1);
  boxes[0].colours.assign(counts.begin(), counts.end());
  std::sort(boxes[0].colours.begin(), boxes[0].colours.end());
  boxes[0].measure();
  while (boxes.size() < static_cast<std::size_t>(max_colours)) {
    // the box with the widest range (ties: more pixels) that can still be split
    std::size_t pick = boxes.size();
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      if (boxes[i].colours.size() < 2) continue;
      if (pick == boxes.size() || boxes[i].range > boxes[pick].range ||
          (boxes[i].range == boxes[pick].range && boxes[i].pixels > boxes[pick].pixels))
        pick = i;
    }
    if (pick == boxes.size()) break;
    auto& b = boxes[pick];
    const int shift = 16 - 8 * b.widest_channel;
    std::sort(b.colours.begin(), b.colours.end(), [shift](const auto& x, const auto& y) {
      const auto vx = (x.first >> shift) & 0xFF, vy = (y.first >> shift) & 0xFF;
      return vx != vy ? vx < vy : x.first < y.first;
    });
    std::uint64_t half = 0;
    std::size_t cut = 1;
    for (; cut < b.colours.size(); ++cut) {
      half += b.colours[cut - 1].second;
      if (2 * half >= b.pixels) break;
    }
    cut = std::min(cut, b.colours.size() - 1);
    detail::colour_box upper;
    upper.colours.assign(b.colours.begin() + static_cast<std::ptrdiff_t>(cut), b.colours.end());
    b.colours.resize(cut);
    b.measure();
    upper.measure();
    boxes.push_back(std::move(upper));
  }
  for (const auto& b : boxes) palette.push_back(b.mean());
  return palette;
}

/// The bytes of an animated GIF of `frames` (all the same size). @throws usage_error for no
/// frames, frames of different sizes, or a size beyond GIF's 65535.
inline std::vector<std::uint8_t> encode_gif(std::span<const gif_frame> frames,
                                            const gif_options& opt = {}) {
  detail::require(!frames.empty(), "frames", "a GIF needs at least one frame");
  const int w = frames[0].image.width, h = frames[0].image.height;
  detail::require(
      w > 0 && h > 0 && w <= 65535 && h <= 65535, "frames",
      "frame size " + std::to_string(w) + "x" + std::to_string(h) + " is outside GIF's 1..65535");
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& f = frames[i].image;
    detail::require(
        f.width == w && f.height == h &&
            f.pixels.size() == static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3,
        "frames",
        "frame " + std::to_string(i) + " is " + std::to_string(f.width) + "x" +
            std::to_string(f.height) + " (" + std::to_string(f.pixels.size()) +
            " bytes), frame 0 is " + std::to_string(w) + "x" + std::to_string(h));
    detail::require(frames[i].delay_cs >= 0 && frames[i].delay_cs <= 65535, "delay_cs",
                    "frame " + std::to_string(i) + ": " + std::to_string(frames[i].delay_cs) +
                        " is outside 0..65535 hundredths of a second");
  }
  std::vector<gif_colour> palette;
  if (opt.palette == gif_palette::fixed) {
    palette = fixed_gif_palette();
  } else {
    palette = detail::median_cut(
        detail::count_colours(
            frames, [](const gif_frame& f) -> const rgb_image& { return f.image; },
            opt.sample_stride),
        256);
  }
  palette.resize(256, gif_colour{0, 0, 0});

  std::vector<std::uint8_t> out = {'G', 'I', 'F', '8', '9', 'a'};
  detail::put16(out, w);
  detail::put16(out, h);
  out.push_back(0xF7);  // global colour table, 8 bits of colour resolution, 256 entries
  out.push_back(0);     // background colour index
  out.push_back(0);     // no aspect ratio
  for (const auto& c : palette) out.insert(out.end(), c.begin(), c.end());
  if (frames.size() > 1) {  // NETSCAPE2.0 application extension: the loop count
    const char* app = "NETSCAPE2.0";
    out.insert(out.end(), {0x21, 0xFF, 0x0B});
    out.insert(out.end(), app, app + 11);
    out.insert(out.end(), {0x03, 0x01});
    detail::put16(out, opt.loop);
    out.push_back(0);
  }
  detail::palette_map map(palette);
  std::vector<std::uint8_t> indices(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (const auto& f : frames) {
    // graphic control extension: disposal "leave in place", no transparency, the delay
    out.insert(out.end(), {0x21, 0xF9, 0x04, 0x04});
    detail::put16(out, f.delay_cs);
    out.insert(out.end(), {0x00, 0x00});
    // image descriptor: the whole screen, no local colour table, not interlaced
    out.push_back(0x2C);
    detail::put16(out, 0);
    detail::put16(out, 0);
    detail::put16(out, w);
    detail::put16(out, h);
    out.push_back(0);
    for (std::size_t i = 0; i < indices.size(); ++i)
      indices[i] = map(f.image.pixels.data() + 3 * i);
    detail::lzw_encode(indices, out);
  }
  out.push_back(0x3B);  // trailer
  return out;
}

/// The same frame delay for every image.
inline std::vector<std::uint8_t> encode_gif(std::span<const rgb_image> images, int delay_cs,
                                            const gif_options& opt = {}) {
  std::vector<gif_frame> frames;
  frames.reserve(images.size());
  for (const auto& img : images) frames.push_back({img, delay_cs});
  return encode_gif(std::span<const gif_frame>(frames), opt);
}

}  // namespace image
PLARE_END_NAMESPACE

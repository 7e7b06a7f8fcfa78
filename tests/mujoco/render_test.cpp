// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cmath>
#include <optional>
#include <string>

#include "test_helpers.hpp"
#if defined(PLARE_HAS_IMAGE)
#include <plare/image/png.hpp>
#endif

using plare::mujoco::drawer_open_env;

namespace {
/// Renders, or returns nothing when no GL context can be made here (the test then skips).
std::optional<plare::rgb_image> try_render(drawer_open_env& env, int w, int h) {
  try {
    return env.render(w, h);
  } catch (const plare::error& e) {
    MESSAGE("rendering skipped: " << e.what());
    return std::nullopt;
  }
}

/// Pixel (u, v) (v = 0 the top row) of world point p through the fixed camera `cam`.
std::array<double, 2> project(const drawer_open_env& env, int cam, const std::array<double, 3>& p,
                              int w, int h) {
  const mjData* d = env.data();
  const double* pos = d->cam_xpos + 3 * cam;
  const double* R = d->cam_xmat + 9 * cam;  // columns: camera x (right), y (up), z (backwards)
  double rel[3] = {p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]};
  const double xc = rel[0] * R[0] + rel[1] * R[3] + rel[2] * R[6];
  const double yc = rel[0] * R[1] + rel[1] * R[4] + rel[2] * R[7];
  const double zc = rel[0] * R[2] + rel[1] * R[5] + rel[2] * R[8];
  const double f = 0.5 * h / std::tan(env.model()->cam_fovy[cam] * M_PI / 360.0);
  return {0.5 * w + f * xc / -zc, 0.5 * h - f * yc / -zc};
}

struct box2 {
  int u0, v0, u1, v1;
};
box2 image_box(const drawer_open_env& env, int cam, const std::array<double, 3>& lo,
               const std::array<double, 3>& hi, int w, int h) {
  double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
  for (int k = 0; k < 8; ++k) {
    const std::array<double, 3> p{k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1],
                                  k & 4 ? hi[2] : lo[2]};
    const auto uv = project(env, cam, p, w, h);
    u0 = std::min(u0, uv[0]), u1 = std::max(u1, uv[0]), v0 = std::min(v0, uv[1]),
    v1 = std::max(v1, uv[1]);
  }
  auto c = [](double x, int n) { return std::clamp(static_cast<int>(x), 0, n - 1); };
  return {c(u0, w), c(v0, h), c(u1, w), c(v1, h)};
}

double mean_abs_diff(const plare::rgb_image& a, const plare::rgb_image& b, const box2& r) {
  double s = 0;
  int n = 0;
  for (int v = r.v0; v <= r.v1; ++v)
    for (int u = r.u0; u <= r.u1; ++u, ++n)
      for (int c = 0; c < 3; ++c) s += std::abs(int(a.at(u, v)[c]) - int(b.at(u, v)[c]));
  return n ? s / (3.0 * n) : 0.0;
}
}  // namespace

TEST_CASE("render: 200x200 default, any size, deterministic, a saved state renders again") {
  drawer_open_env env;
  plare::rng g(21);
  env.reset(g);
  auto first = try_render(env, 200, 200);
  if (!first) return;
  CHECK(first->width == 200);
  CHECK(first->height == 200);
  CHECK(env.render().pixels ==
        first->pixels);  // the default size, and nothing changes between calls
  const auto small = env.render(64, 48);
  CHECK(small.width == 64);
  CHECK(small.height == 48);
  const auto big = env.render(800, 700);  // larger than the model's offscreen buffer: it grows
  CHECK(big.width == 800);
  CHECK(big.height == 700);
  CHECK_THROWS_AS(env.render(0, 10), plare::config_error);
  const auto s = env.save_state();
  Eigen::Vector4d a;
  for (int t = 0; t < 40; ++t) {
    plare::mujoco::drawer_open_expert(env.observation(), a);
    env.step(a);
  }
  CHECK(env.render().pixels != first->pixels);
  env.restore_state(s);
  CHECK(env.render().pixels == first->pixels);
}

TEST_CASE(
    "render: upright and not mirrored; start and solved frames differ where the drawer opens") {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  drawer_open_env env(c);
  plare::rng g(8);
  env.reset(g);
  const int W = 200, H = 200;
  auto start = try_render(env, W, H);
  if (!start) return;
  const int cam = mj_name2id(env.model(), mjOBJ_CAMERA, "plr_corner");
  REQUIRE(cam >= 0);
  const double x0 = env.task().drawer_x();
  // the case top (blue) is where the projection puts it: a vertical flip or a mirror moves it
  const auto top = project(env, cam, {x0, 0.9, 0.168}, W, H);
  CHECK(top[0] > W / 2);  // +y (the far end of the table) is on the right
  const auto* px = start->at(static_cast<int>(top[0]), static_cast<int>(top[1]));
  CHECK(int(px[2]) > int(px[0]) + 30);
  // the table (brown) is at the bottom of the frame, the sky (blue-grey) at the top right
  const auto* table = start->at(W / 2, H - 5);
  CHECK(int(table[0]) > int(table[2]) + 30);
  const auto* sky = start->at(W - 3, 2);
  CHECK(int(sky[2]) >= int(sky[0]));

  Eigen::Vector4d a;
  bool solved = false;
  for (int t = 0; t < 250 && !solved; ++t) {
    plare::mujoco::drawer_open_expert(env.observation(), a);
    solved = env.step(a).success;
  }
  REQUIRE(solved);
  const auto done = env.render(W, H);
  // the space in front of the case that the open drawer fills: y 0.66..0.80, drawer height
  const auto opened = image_box(env, cam, {x0 - 0.08, 0.67, 0.04}, {x0 + 0.08, 0.79, 0.14}, W, H);
  // a region far from drawer and arm: the near-left corner of the table
  const auto still = image_box(env, cam, {0.45, 0.25, 0.0}, {0.6, 0.35, 0.0}, W, H);
  const double changed = mean_abs_diff(*start, done, opened);
  const double unchanged = mean_abs_diff(*start, done, still);
  MESSAGE("mean pixel change in the drawer's region " << changed << ", elsewhere " << unchanged);
  CHECK(changed > 25.0);
  CHECK(unchanged < 3.0);
#if defined(PLARE_HAS_IMAGE)
  // the frames survive a PNG round trip
  CHECK(plare::image::decode_png(plare::image::encode_png(done)).pixels == done.pixels);
#endif
}

// SPDX-License-Identifier: MIT
/// @file mujoco/render.hpp
/// @brief Offscreen rendering of a MuJoCo model through OSMesa (software GL, no display, no GPU).
///
/// Frames come back as `plare::rgb_image`, top row first: OpenGL reads bottom-up, so the rows are
/// reversed here, and nothing else is done to them (the cameras are upright, so there is no
/// mirroring; see the orientation test in tests/mujoco).
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/render.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <GL/osmesa.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "plare/config.hpp"
#include "plare/core/error.hpp"
#include "plare/core/image.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {

/// An OSMesa GL context with MuJoCo's scene and render context for one model. Not copyable
/// (GL resources); one per thread. The offscreen framebuffer grows on demand, so any frame size
/// up to GL's limit works.
class offscreen_renderer {
 public:
  /// Creates the GL context; throws `plare::error` if OSMesa cannot (tests skip on that).
  explicit offscreen_renderer(mjModel* m, int max_geoms = 2000) : model_(m) {
    ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (!ctx_) throw error("plare: OSMesa could not create a GL context (is libOSMesa installed?)");
    mjv_defaultScene(&scene_);
    mjr_defaultContext(&con_);
    mjv_defaultOption(&opt_);
    mjv_defaultCamera(&cam_);
    try {
      make_current(std::max(m->vis.global.offwidth, 64), std::max(m->vis.global.offheight, 64));
      mjv_makeScene(m, &scene_, max_geoms);
      build_context();
    } catch (...) {
      release();
      throw;
    }
  }
  offscreen_renderer(const offscreen_renderer&) = delete;
  offscreen_renderer& operator=(const offscreen_renderer&) = delete;
  ~offscreen_renderer() { release(); }

  /// Visual options (geom and site groups shown, frames, ...), applied to every frame.
  mjvOption& options() noexcept { return opt_; }

  /// Renders `d` (positions must be current: mj_kinematics or mj_forward) from the fixed camera
  /// `camera` (a model camera id; -1 is MuJoCo's free camera) at width x height.
  rgb_image render(const mjData* d, int camera, int width, int height) {
    if (width <= 0 || height <= 0)
      throw config_error("render size", std::to_string(width) + "x" + std::to_string(height) + " is not positive");
    if (width > con_.offWidth || height > con_.offHeight) {
      // the offscreen buffer is sized from the model at context creation: grow and rebuild
      model_->vis.global.offwidth = std::max(width, con_.offWidth);
      model_->vis.global.offheight = std::max(height, con_.offHeight);
      make_current(model_->vis.global.offwidth, model_->vis.global.offheight);
      mjr_freeContext(&con_);
      build_context();
      if (width > con_.offWidth || height > con_.offHeight)
        throw config_error("render size", std::to_string(width) + "x" + std::to_string(height) +
                                              " exceeds the GL framebuffer limit");
    } else {
      make_current(buffer_w_, buffer_h_);
    }
    if (camera >= 0) {
      cam_.type = mjCAMERA_FIXED;
      cam_.fixedcamid = camera;
    } else {
      cam_.type = mjCAMERA_FREE;
    }
    mjv_updateScene(model_, const_cast<mjData*>(d), &opt_, nullptr, &cam_, mjCAT_ALL, &scene_);
    const mjrRect viewport{0, 0, width, height};
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    mjr_render(viewport, &scene_, &con_);
    rows_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
    mjr_readPixels(rows_.data(), nullptr, viewport, &con_);
    rgb_image img(width, height);
    const std::size_t row = static_cast<std::size_t>(width) * 3;
    for (int y = 0; y < height; ++y)  // GL is bottom-up; images are top row first
      std::memcpy(img.pixels.data() + static_cast<std::size_t>(y) * row,
                  rows_.data() + static_cast<std::size_t>(height - 1 - y) * row, row);
    return img;
  }

 private:
  void make_current(int w, int h) {
    if (w != buffer_w_ || h != buffer_h_) {
      buffer_.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4, 0);
      buffer_w_ = w;
      buffer_h_ = h;
    }
    if (!OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, w, h))
      throw error("plare: OSMesa could not make its GL context current");
  }
  void build_context() {
    mjr_makeContext(model_, &con_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    if (con_.currentBuffer != mjFB_OFFSCREEN) throw error("plare: MuJoCo has no offscreen framebuffer in this GL context");
  }
  void release() noexcept {
    if (ctx_) {
      OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, buffer_w_, buffer_h_);
      mjr_freeContext(&con_);
      mjv_freeScene(&scene_);
      OSMesaDestroyContext(ctx_);
      ctx_ = nullptr;
    }
  }

  mjModel* model_;
  OSMesaContext ctx_ = nullptr;
  std::vector<unsigned char> buffer_, rows_;
  int buffer_w_ = 0, buffer_h_ = 0;
  mjvScene scene_{};
  mjrContext con_{};
  mjvOption opt_{};
  mjvCamera cam_{};
};

}  // namespace mujoco
PLARE_END_NAMESPACE

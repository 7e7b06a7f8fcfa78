// SPDX-License-Identifier: MIT
/// @file mujoco/render.hpp
/// @brief Offscreen rendering of a MuJoCo model: through OSMesa (software GL, no display, no GPU;
///        the default) or, when plare::mujoco is configured with -DPLARE_MUJOCO_GL=egl (it then
///        defines PLARE_MUJOCO_EGL), through headless EGL on the first EGL device that
///        initialises (a GPU where there is one; Mesa's software device otherwise).
///
/// Frames come back as `plare::rgb_image`, top row first: OpenGL reads bottom-up, so the rows are
/// reversed here, and nothing else is done to them (the cameras are upright, so there is no
/// mirroring; see the orientation test in tests/mujoco).
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/render.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#if defined(PLARE_MUJOCO_EGL)
#include <EGL/egl.h>
#include <EGL/eglext.h>
#else
#include <GL/osmesa.h>
#endif
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "plare/config.hpp"
#include "plare/core/error.hpp"
#include "plare/core/image.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

namespace detail {
#if defined(PLARE_MUJOCO_EGL)
/// A headless EGL context (no surface: MuJoCo renders into its own framebuffer object).
class gl_context {
 public:
  gl_context() {
    auto query =
        reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!query || !get_display)
      throw error("plare: EGL has no device enumeration (EGL_EXT_device_enumeration)");
    EGLDeviceEXT devices[16];
    EGLint n = 0;
    if (!query(16, devices, &n) || n <= 0) throw error("plare: EGL found no devices");
    for (EGLint i = 0; i < n && display_ == EGL_NO_DISPLAY; ++i) {
      EGLDisplay d = get_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
      EGLint major = 0, minor = 0;
      if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) display_ = d;
    }
    if (display_ == EGL_NO_DISPLAY) throw error("plare: no EGL device could be initialised");
    const EGLint attributes[] = {EGL_RED_SIZE,
                                 8,
                                 EGL_GREEN_SIZE,
                                 8,
                                 EGL_BLUE_SIZE,
                                 8,
                                 EGL_ALPHA_SIZE,
                                 8,
                                 EGL_DEPTH_SIZE,
                                 24,
                                 EGL_STENCIL_SIZE,
                                 8,
                                 EGL_COLOR_BUFFER_TYPE,
                                 EGL_RGB_BUFFER,
                                 EGL_SURFACE_TYPE,
                                 EGL_PBUFFER_BIT,
                                 EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_BIT,
                                 EGL_NONE};
    EGLConfig config;
    EGLint found = 0;
    if (!eglChooseConfig(display_, attributes, &config, 1, &found) || found < 1 ||
        !eglBindAPI(EGL_OPENGL_API)) {
      eglTerminate(display_);
      throw error("plare: EGL has no suitable OpenGL configuration");
    }
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, nullptr);
    if (context_ == EGL_NO_CONTEXT) {
      eglTerminate(display_);
      throw error("plare: EGL could not create an OpenGL context");
    }
  }
  gl_context(const gl_context&) = delete;
  gl_context& operator=(const gl_context&) = delete;
  ~gl_context() {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(display_, context_);
  }
  void make_current(int, int) {
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_))
      throw error("plare: EGL could not make its context current");
  }

 private:
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
};
#else
/// An OSMesa context rendering into a client buffer (MuJoCo renders into its own framebuffer
/// object; the buffer only has to exist).
class gl_context {
 public:
  gl_context() {
    ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (!ctx_) throw error("plare: OSMesa could not create a GL context (is libOSMesa installed?)");
  }
  gl_context(const gl_context&) = delete;
  gl_context& operator=(const gl_context&) = delete;
  ~gl_context() { OSMesaDestroyContext(ctx_); }
  void make_current(int w, int h) {
    if (w != w_ || h != h_) {
      buffer_.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4, 0);
      w_ = w;
      h_ = h;
    }
    if (!OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, w, h))
      throw error("plare: OSMesa could not make its GL context current");
  }

 private:
  OSMesaContext ctx_ = nullptr;
  std::vector<unsigned char> buffer_;
  int w_ = 0, h_ = 0;
};
#endif
}  // namespace detail

/// A GL context with MuJoCo's scene and render context for one model. Not copyable
/// (GL resources); one per thread. The offscreen framebuffer grows on demand, so any frame size
/// up to GL's limit works.
class offscreen_renderer {
 public:
  /// Creates the GL context; throws `plare::error` if it cannot (tests skip on that).
  explicit offscreen_renderer(mjModel* m, int max_geoms = 2000)
      : model_(m), gl_(std::make_unique<detail::gl_context>()) {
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
      throw usage_error("render size",
                        std::to_string(width) + "x" + std::to_string(height) + " is not positive");
    if (width > con_.offWidth || height > con_.offHeight) {
      // the offscreen buffer is sized from the model at context creation: grow and rebuild
      model_->vis.global.offwidth = std::max(width, con_.offWidth);
      model_->vis.global.offheight = std::max(height, con_.offHeight);
      make_current(model_->vis.global.offwidth, model_->vis.global.offheight);
      mjr_freeContext(&con_);
      build_context();
      if (width > con_.offWidth || height > con_.offHeight)
        throw usage_error("render size", std::to_string(width) + "x" + std::to_string(height) +
                                             " exceeds the GL framebuffer limit");
    } else {
      make_current(con_.offWidth, con_.offHeight);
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
  void make_current(int w, int h) { gl_->make_current(w, h); }
  void build_context() {
    mjr_makeContext(model_, &con_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    if (con_.currentBuffer != mjFB_OFFSCREEN)
      throw error("plare: MuJoCo has no offscreen framebuffer in this GL context");
  }
  void release() noexcept {
    if (gl_) {
      try {
        gl_->make_current(std::max(con_.offWidth, 64), std::max(con_.offHeight, 64));
      } catch (...) {  // nothing to free on a context that cannot be made current
      }
      mjr_freeContext(&con_);
      mjv_freeScene(&scene_);
      gl_.reset();
    }
  }

  mjModel* model_;
  std::unique_ptr<detail::gl_context> gl_;
  std::vector<unsigned char> rows_;
  mjvScene scene_{};
  mjrContext con_{};
  mjvOption opt_{};
  mjvCamera cam_{};
};

}  // namespace mujoco
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
// Shared by the drawer-open Gemini tests and their kill-test driver: the dataset, the teacher
// and renderer settings, and the rule the fake model answers by.
#pragma once

#include <cmath>
#include <plare/core/image.hpp>
#include <plare/env/generate.hpp>
#include <plare/http/gemini.hpp>
#include <plare/http/openai.hpp>
#include <plare/label/frames.hpp>
#include <plare/mujoco/tasks.hpp>
#include <string>
#include <vector>

namespace plare_test {

inline constexpr int frame_size = 64;  // small frames keep the test quick; PLARE's is 200
inline constexpr plare::index segment_length = 64;
inline constexpr const char* camera = "corner2";

inline const plare::task_registry& drawer_tasks() {
  static const plare::task_registry r = [] {
    plare::task_registry t;
    plare::mujoco::register_tasks(t);
    return t;
  }();
  return r;
}

inline plare::any_environment drawer_env() {
  return drawer_tasks().find("drawer-open").make_environment({100});
}

/// 4 episodes of 100 steps of the noisy expert: drawers at every stage of opening.
inline plare::trajectory_dataset<double> drawer_dataset() {
  const auto& task = drawer_tasks().find("drawer-open");
  auto env = drawer_env();
  plare::behaviour_options b;
  b.episodes = 4;
  b.noise = 0.8;
  plare::rng g(2026);
  return plare::generate_dataset<double>(task, env, b, g);
}

inline plare::state_renderer drawer_renderer(plare::index threads = 2) {
  plare::state_renderer_options o;
  o.camera = camera;
  o.width = o.height = frame_size;
  o.threads = threads;
  o.cache_frames = 4096;  // 400 states: each rendered once
  return plare::state_renderer(drawer_env, o);
}

inline double brightness(const plare::rgb_image& f) {
  double s = 0;
  for (auto v : f.pixels) s += v;
  return s / static_cast<double>(f.pixels.size());
}

/// The fake model's rule: the segment whose last frame is brighter; equal within 0.05 levels.
inline std::string brighter_last(const std::vector<plare::rgb_image>& a,
                                 const std::vector<plare::rgb_image>& b) {
  const double d = brightness(b.back()) - brightness(a.back());
  return d > 0.05 ? "second" : d < -0.05 ? "first" : "no difference";
}

inline plare::http::gemini_options drawer_teacher_options(const std::string& base_url,
                                                          const std::string& key,
                                                          double clock_factor) {
  plare::http::gemini_options o;
  o.base_url = base_url;
  o.model = "gemini-test-flash";
  o.api_key = key;
  o.prompts =
      plare::http::load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.total_timeout_ms = 2000;  // the fake's slow answer takes 2.5 s
  o.http.connect_timeout_ms = 5000;
  o.http.max_host_connections = 16;
  o.http.retry.max_attempts = 8;  // two injected faults at most, timeouts under load to spare
  o.http.time = std::make_shared<plare::http::fast_clock>(clock_factor);
  o.price_in = 0.30;
  o.price_out = 2.50;
  return o;
}

/// The same settings for the OpenAI-compatible teacher (`base_url` ends in /v1).
inline plare::http::openai_options drawer_openai_options(const std::string& base_url,
                                                         const std::string& key,
                                                         double clock_factor) {
  plare::http::openai_options o;
  o.base_url = base_url;
  o.model = "gemini-test-flash";
  o.api_key = key;
  o.prompts =
      plare::http::load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.total_timeout_ms = 2000;  // the fake's slow answer takes 2.5 s
  o.http.connect_timeout_ms = 5000;
  o.http.max_host_connections = 16;
  o.http.retry.max_attempts = 8;
  o.http.time = std::make_shared<plare::http::fast_clock>(clock_factor);
  o.price_in = 0.30;
  o.price_out = 2.50;
  return o;
}

}  // namespace plare_test

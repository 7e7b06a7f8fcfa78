// SPDX-License-Identifier: MIT
/// @file label/frames.hpp
/// @brief What a VLM teacher is shown: `rendered_segment` (a segment with the frames of the steps
///        the run's `FrameSelector` picked), the `FrameRenderer` concept, and `state_renderer`,
///        which re-renders those frames from a dataset's stored simulator states.
///
/// Datasets store simulator states, never images (README "drawer-open on MuJoCo"), so a VLM run
/// restores each selected state into an environment of the dataset's task and renders it. OSMesa
/// (and EGL) contexts belong to one thread, so every rendering thread has its own environment:
/// `make_worker()` is called once per thread.
#pragma once

#include <concepts>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "plare/concepts/segment.hpp"
#include "plare/core/error.hpp"
#include "plare/core/image.hpp"
#include "plare/core/segment.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

/// A segment together with the frames a VLM teacher sees of it: `frames()[i]` is the rendering
/// of step `frame_steps()[i]` (an index within the segment, ascending). `images` is free for the
/// teacher: a teacher with `prepare(rendered_segment&) const` fills it on the rendering thread
/// (e.g. the encoded PNGs it sends), so that work stays off the thread that drives the network.
template <Real Scalar>
class rendered_segment : public segment_view<Scalar> {
 public:
  rendered_segment(segment_view<Scalar> view, std::vector<index> steps,
                   std::vector<rgb_image> frames)
      : segment_view<Scalar>(view), steps_(std::move(steps)), frames_(std::move(frames)) {
    if (steps_.size() != frames_.size())
      throw internal_error("rendered_segment: " + std::to_string(steps_.size()) + " steps but " +
                           std::to_string(frames_.size()) + " frames");
  }
  const std::vector<index>& frame_steps() const noexcept { return steps_; }
  const std::vector<rgb_image>& frames() const noexcept { return frames_; }

  std::vector<std::string> images;  ///< teacher-prepared payloads (see above)

 private:
  std::vector<index> steps_;
  std::vector<rgb_image> frames_;
};

/// A `Segment` that carries its frames (what image teachers take).
template <class S>
concept FramedSegment = Segment<S> && requires(const S& s) {
  { s.frame_steps() } -> std::convertible_to<const std::vector<index>&>;
  { s.frames() } -> std::convertible_to<const std::vector<rgb_image>&>;
};

/// A type R satisfies `FrameRenderer<R, Scalar>` if `r.make_worker()` returns a callable that,
/// on one thread, renders `std::vector<rgb_image>` for `(const segment_view<Scalar>&, const
/// std::vector<index>& steps)`; `r.threads()` says how many rendering threads to run;
/// `r.settings()` (JSON text) describes what it renders (camera, size), stored with the labels.
template <class R, class Scalar>
concept FrameRenderer = requires(const R& r) {
  { r.threads() } -> std::convertible_to<index>;
  { r.settings() } -> std::convertible_to<std::string>;
  {
    r.make_worker()(std::declval<const segment_view<Scalar>&>(),
                    std::declval<const std::vector<index>&>())
    } -> std::same_as<std::vector<rgb_image>>;
};

struct state_renderer_options {
  std::string camera;  ///< camera name (empty: the environment's default view)
  int width = 200;     ///< PLARE's 200 x 200
  int height = 200;
  index threads = 2;  ///< rendering threads, each with its own environment and GL context
  /// Keep up to this many rendered frames, shared by the threads, so a state that several
  /// pairs show is rendered once (0: no cache). A 200 x 200 frame takes 120 kB.
  std::size_t cache_frames = 0;
};

/// Renders frames by restoring the dataset's stored simulator state of each step into an
/// environment made by `make_environment` (one per rendering thread).
class state_renderer {
 public:
  state_renderer(std::function<any_environment()> make_environment, state_renderer_options o)
      : make_(std::move(make_environment)), opt_(std::move(o)) {
    detail::require(opt_.width > 0 && opt_.height > 0, "size", [&] {
      return std::to_string(opt_.width) + "x" + std::to_string(opt_.height) + " is not positive";
    });
    detail::require(opt_.threads >= 1, "render-threads", "must be >= 1");
    // one environment now: checks that it renders, knows the camera and saves states
    auto env = make_();
    if (!env.renderable())
      throw usage_error("teacher", "the task does not render, so a VLM teacher cannot see it");
    if (!env.stateful())
      throw usage_error("teacher",
                        "the task cannot restore states, so its frames cannot be re-rendered");
    if (!opt_.camera.empty()) {
      const auto cams = env.cameras();
      bool known = false;
      std::string list;
      for (const auto& c : cams) {
        known |= c == opt_.camera;
        list += (list.empty() ? "" : ", ") + c;
      }
      if (!known)
        throw usage_error("camera",
                          "unknown camera '" + opt_.camera + "' (the task has: " + list + ")");
    }
    state_dim_ = env.state_dim();
    cache_ = std::make_shared<frame_cache>(opt_.cache_frames);
  }

  /// Checks that `ds` has states this task can restore (data_error naming the field if not).
  template <Real Scalar>
  void check(const trajectory_dataset<Scalar>& ds, const std::string& where) const {
    if (!ds.has_states())
      throw data_error(where, "state_dim",
                       "is 0: the dataset has no simulator states to render frames from");
    if (ds.state_dim() != state_dim_)
      throw data_error(where, "state_dim",
                       std::to_string(ds.state_dim()) + " values per state, the task saves " +
                           std::to_string(state_dim_));
  }

  index threads() const noexcept { return opt_.threads; }
  const state_renderer_options& options() const noexcept { return opt_; }
  std::string settings() const {
    return "{\"camera\":\"" + opt_.camera + "\",\"width\":" + std::to_string(opt_.width) +
           ",\"height\":" + std::to_string(opt_.height) + "}";
  }

  /// One thread's renderer: its own environment (and so its own GL context).
  auto make_worker() const {
    auto env = std::make_shared<any_environment>(make_());
    return [env, o = opt_, cache = cache_](const auto& seg, const std::vector<index>& steps) {
      std::vector<rgb_image> out;
      out.reserve(steps.size());
      const auto states = seg.states();
      for (const auto t : steps) {
        if (t < 0 || t >= seg.length())
          throw usage_error("frames", "step " + std::to_string(t) + " is outside a segment of " +
                                          std::to_string(seg.length()));
        const auto col = states.col(t);
        const frame_cache::key k{col.data(), static_cast<std::uint64_t>(seg.global_begin() + t)};
        if (auto hit = cache->find(k)) {
          out.push_back(*hit);
          continue;
        }
        env->restore_state(
            std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
        out.push_back(env->render(o.width, o.height, o.camera));
        cache->insert(k, out.back());
      }
      return out;
    };
  }
  /// Frames rendered and frames served from the cache so far.
  std::size_t cache_hits() const { return cache_->hits(); }

 private:
  /// Rendered frames by state (the state's address in the dataset and its global step).
  class frame_cache {
   public:
    using key = std::pair<const double*, std::uint64_t>;
    explicit frame_cache(std::size_t cap) : cap_(cap) {}
    std::shared_ptr<const rgb_image> find(const key& k) {
      if (cap_ == 0) return nullptr;
      std::lock_guard lk(m_);
      auto it = map_.find(k);
      if (it == map_.end()) return nullptr;
      ++hits_;
      return it->second;
    }
    void insert(const key& k, const rgb_image& img) {
      if (cap_ == 0) return;
      std::lock_guard lk(m_);
      if (map_.size() < cap_) map_.emplace(k, std::make_shared<const rgb_image>(img));
    }
    std::size_t hits() const {
      std::lock_guard lk(m_);
      return hits_;
    }

   private:
    std::size_t cap_;
    mutable std::mutex m_;
    std::map<key, std::shared_ptr<const rgb_image>> map_;
    std::size_t hits_ = 0;
  };

  std::function<any_environment()> make_;
  state_renderer_options opt_;
  index state_dim_ = 0;
  std::shared_ptr<frame_cache> cache_ = std::make_shared<frame_cache>(0);
};

PLARE_END_NAMESPACE

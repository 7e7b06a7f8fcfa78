// SPDX-License-Identifier: MIT
/// @file embed/similarity.hpp
/// @brief Similarity rewards (the paper's IQL-CLIP and IQL-RoboCLIP baselines, issue 19):
///        reward of step t = cosine similarity between the embedding of what the camera sees
///        (the frame of the state after action t, or a clip of the last `clip` such frames) and
///        the embedding of the task text; then the same IQL as on true rewards.
///
/// `point_mass_progress_embedder` is a test embedder made from pixels (no learned weights: none
/// can be installed here): it finds the red point and the green goal in a point-mass render,
/// and its image vector turns away from the text's as they part, so the similarity rises with
/// task progress. A real encoder (CLIP, S3D as an ONNX model the user brings) is plugged in by
/// writing a type with the `Embedder` members (see the page in the README).
#pragma once

#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "plare/concepts/embedder.hpp"
#include "plare/core/dataset.hpp"
#include "plare/core/error.hpp"
#include "plare/env/any_environment.hpp"

PLARE_BEGIN_NAMESPACE

/// Cosine similarity of two vectors of equal length (0 if either is zero).
inline double cosine_similarity(const std::vector<float>& a, const std::vector<float>& b) {
  if (!(a.size() == b.size())) [[unlikely]]
    throw usage_error("embedding", "vectors of " + std::to_string(a.size()) + " and " +
                                       std::to_string(b.size()) + " entries");
  double ab = 0, aa = 0, bb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ab += static_cast<double>(a[i]) * b[i];
    aa += static_cast<double>(a[i]) * a[i];
    bb += static_cast<double>(b[i]) * b[i];
  }
  return aa > 0 && bb > 0 ? ab / std::sqrt(aa * bb) : 0.0;
}

/// How similarity rewards are made.
struct similarity_options {
  int width = 64, height = 64;  ///< render size
  index clip = 1;               ///< frames per embedding: 1 (CLIP-style) or more (a video encoder)
  std::string camera;           ///< "" : the environment's default view
};

/// Similarity rewards for every step of `ds`: the state after action t is the state of step
/// t + 1 (the last step of an episode, whose next state is not stored, reuses its own state);
/// with clip k the frames of the last k of those states within the episode are embedded
/// together. `env` must be stateful and renderable (it is restored to the dataset's states).
/// @throws usage_error if the dataset has no states or the environment cannot render them.
template <Real S, class E>
std::vector<S> similarity_rewards(const trajectory_dataset<S>& ds, any_environment& env,
                                  const E& embedder, std::string_view text,
                                  const similarity_options& o = {}) {
  static_assert(check_embedder<E>());
  if (!ds.has_states()) [[unlikely]]
    throw usage_error(
        "rewards",
        "similarity rewards render the dataset's simulator states, and this dataset has none");
  if (!(env.stateful() && env.renderable())) [[unlikely]]
    throw usage_error("rewards",
                      "similarity rewards need an environment that restores states and renders");
  if (!(o.clip >= 1)) [[unlikely]]
    throw usage_error("clip", "must be >= 1, got " + std::to_string(o.clip));
  const std::vector<float> goal = embedder.embed_text(text);
  std::vector<S> out(static_cast<std::size_t>(ds.step_count()));
  std::vector<rgb_image> frames;
  for (index e = 0; e < ds.episode_count(); ++e) {
    const episode_span sp = ds.episode(e);
    frames.clear();
    for (index t = 0; t < sp.length; ++t) {
      const index g = sp.begin + std::min(t + 1, sp.length - 1);
      const auto st = ds.states().col(g);
      env.restore_state(std::span<const double>(st.data(), static_cast<std::size_t>(st.size())));
      frames.push_back(env.render(o.width, o.height, o.camera));
      if (static_cast<index>(frames.size()) > o.clip) frames.erase(frames.begin());
      out[static_cast<std::size_t>(sp.begin + t)] =
          static_cast<S>(cosine_similarity(embedder.embed_frames(frames), goal));
    }
  }
  return out;
}

/// A copy of `ds` with its rewards replaced by `rewards` (one per step).
template <Real S>
trajectory_dataset<S> with_rewards(trajectory_dataset<S> ds, const std::vector<S>& rewards) {
  if (!(static_cast<index>(rewards.size()) == ds.step_count())) [[unlikely]]
    throw usage_error("rewards", std::to_string(rewards.size()) + " rewards for " +
                                     std::to_string(ds.step_count()) + " steps");
  if (!ds.has_rewards()) [[unlikely]]
    throw usage_error("rewards", "the dataset was built without a reward array");
  *ds.raw().rewards = rewards;
  return ds;
}

/// The test embedder of the point-mass task (see the file comment): the image vector of a frame
/// is (1, k d) with d the distance in pixels (over the image width) between the red point's and
/// the green goal's centroids, the text vector (1, 0) for a text about reaching the goal; so the
/// similarity 1 / sqrt(1 + k^2 d^2) rises as the point nears the goal. A clip uses its last frame
/// minus half the progress over the clip (a video encoder sees motion). Any other text embeds as
/// (0, 1): the similarity then falls with progress.
struct point_mass_progress_embedder {
  using embedder_concept = embedder_tag;
  double k = 4.0;

  index dimension() const noexcept { return 2; }
  std::string name() const { return "point-mass-progress"; }
  std::vector<float> embed_text(std::string_view text) const {
    const bool goal = text.find("goal") != std::string_view::npos;
    return goal ? std::vector<float>{1.0f, 0.0f} : std::vector<float>{0.0f, 1.0f};
  }
  std::vector<float> embed_frames(std::span<const rgb_image> clip) const {
    if (clip.empty()) [[unlikely]]
      throw usage_error("frames", "an embedding needs at least one frame");
    const double last = distance(clip.back()), first = distance(clip.front());
    const double d = std::max(0.0, last - 0.5 * (first - last));
    return {1.0f, static_cast<float>(k * d)};
  }

  /// Distance between the centroids of the red and the green pixels, over the width (0 if
  /// either is hidden: the point covers the goal).
  static double distance(const rgb_image& img) {
    double rx = 0, ry = 0, gx = 0, gy = 0, rn = 0, gn = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const auto* p = img.at(x, y);
        if (p[0] > 150 && p[1] < 100 && p[2] < 100) rx += x, ry += y, ++rn;
        if (p[1] > 120 && p[0] < 100 && p[2] < 120) gx += x, gy += y, ++gn;
      }
    if (rn == 0 || gn == 0) return 0.0;
    return std::hypot(rx / rn - gx / gn, ry / rn - gy / gn) / img.width;
  }
};
static_assert(Embedder<point_mass_progress_embedder>);

PLARE_END_NAMESPACE

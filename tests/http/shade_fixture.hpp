// SPDX-License-Identifier: MIT
// The shaded-frame fixture of the fake-server tests of both VLM teachers: a one-dimensional
// dataset whose frames are painted with the observation's brightness, a renderer that paints
// them, and the fake model's rule (the segment whose last frame is brighter makes more progress).
#pragma once

#include <Eigen/Core>
#include <plare/core/dataset.hpp>
#include <plare/core/rng.hpp>
#include <plare/core/image.hpp>
#include <string>
#include <vector>

namespace plare_test {

/// 3 frames per segment, 32 x 32 here (size does not matter to the logic), shade = brightness.
inline plare::rgb_image shade_frame(int shade, int salt) {
  plare::rgb_image img(32, 32);
  for (std::size_t i = 0; i < img.pixels.size(); ++i)
    img.pixels[i] = static_cast<std::uint8_t>(shade + (i + salt) % 3);
  return img;
}
inline double mean(const plare::rgb_image& f) {
  double s = 0;
  for (auto v : f.pixels) s += v;
  return s / static_cast<double>(f.pixels.size());
}
/// The rule: the segment whose last frame is brighter makes more progress; equal within 1.
inline std::string brighter(const std::vector<plare::rgb_image>& a,
                            const std::vector<plare::rgb_image>& b) {
  const double d = mean(b.back()) - mean(a.back());
  return d > 1 ? "second" : d < -1 ? "first" : "no difference";
}

/// Frames painted from the first observation dimension (in [0, 1]) at each selected step.
struct shade_renderer {
  plare::index threads() const { return 2; }
  std::string settings() const { return R"({"camera":"shade","width":32,"height":32})"; }
  auto make_worker() const {
    return [](const auto& seg, const std::vector<plare::index>& steps) {
      std::vector<plare::rgb_image> out;
      for (auto t : steps)
        out.push_back(shade_frame(static_cast<int>(20 + 200 * seg.observations()(0, t)),
                                  static_cast<int>(t)));
      return out;
    };
  }
};

inline plare::trajectory_dataset<double> shade_dataset(int episodes, int T, std::uint64_t seed) {
  plare::trajectory_dataset<double> ds(1, 1, 1, true);
  plare::rng g(seed);
  for (int e = 0; e < episodes; ++e) {
    Eigen::MatrixXd obs(1, T), act = Eigen::MatrixXd::Zero(1, T), st = Eigen::MatrixXd::Zero(1, T);
    Eigen::VectorXd rew = Eigen::VectorXd::Zero(T);
    for (int t = 0; t < T; ++t) obs(0, t) = plare::uniform01(g);
    ds.add_episode(obs, act, rew, st, std::vector<std::uint8_t>(static_cast<std::size_t>(T), 0));
  }
  return ds;
}

}  // namespace plare_test

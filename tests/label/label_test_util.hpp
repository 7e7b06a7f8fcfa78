// SPDX-License-Identifier: MIT
// Helpers shared by the label tests and the kill-test driver.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <plare/core/dataset.hpp>
#include <plare/core/rng.hpp>
#include <plare/concepts/frame_selector.hpp>
#include <plare/core/types.hpp>
#include <string>
#include <vector>

namespace plare_test {

/// `episodes` episodes of `T` steps with seeded random rewards (so return comparisons are
/// rarely ties), 2-D observations, 1-D actions, no states.
inline plare::trajectory_dataset<float> random_dataset(plare::index episodes, plare::index T,
                                                       std::uint64_t seed) {
  plare::trajectory_dataset<float> ds(2, 1, 0, true);
  plare::rng g(seed);
  for (plare::index e = 0; e < episodes; ++e) {
    Eigen::MatrixXf obs(2, T), act(1, T);
    Eigen::VectorXf rew(T);
    for (plare::index t = 0; t < T; ++t) {
      obs(0, t) = static_cast<float>(plare::uniform01(g));
      obs(1, t) = static_cast<float>(e);
      act(0, t) = static_cast<float>(plare::uniform(g, -1, 1));
      rew(t) = static_cast<float>(plare::uniform01(g));
    }
    ds.add_episode(obs, act, rew, Eigen::MatrixXd(0, T),
                   std::vector<std::uint8_t>(static_cast<std::size_t>(T), 0));
  }
  return ds;
}

/// Shows the first, middle and last step (the shape of PLARE's [0, 4, 7] of 8).
struct three_frames {
  using frame_selector_concept = plare::frame_selector_tag;
  std::string name() const { return "three-frames"; }
  std::vector<plare::index> select(plare::index L) const { return {0, L / 2, L - 1}; }
};

/// A fresh directory under the build tree, removed at scope exit.
struct temp_dir {
  std::filesystem::path path;
  explicit temp_dir(const std::string& name) {
    path = std::filesystem::path(PLARE_TEST_BINARY_DIR) /
           ("tmp_" + name + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~temp_dir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

}  // namespace plare_test

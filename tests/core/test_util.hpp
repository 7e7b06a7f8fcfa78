// SPDX-License-Identifier: MIT
// Small helpers shared by the core tests.
#pragma once

#include <plare/core/dataset.hpp>
#include <plare/core/rng.hpp>
#include <vector>

namespace plare_test {

/// A dataset of `lengths.size()` episodes with deterministic contents: observation column t of
/// episode e is (e, t, e + t), action (t / 10), reward t, states (e * 1000 + t).
inline plare::trajectory_dataset<double> ramp_dataset(const std::vector<plare::index>& lengths) {
  plare::trajectory_dataset<double> ds(3, 1, 1, true);
  for (std::size_t e = 0; e < lengths.size(); ++e) {
    const auto T = lengths[e];
    Eigen::MatrixXd obs(3, T), act(1, T), st(1, T);
    Eigen::VectorXd rew(T);
    std::vector<std::uint8_t> succ(static_cast<std::size_t>(T), 0);
    for (plare::index t = 0; t < T; ++t) {
      obs.col(t) << static_cast<double>(e), static_cast<double>(t),
          static_cast<double>(e) + static_cast<double>(t);
      act(0, t) = static_cast<double>(t) / 10.0;
      rew(t) = static_cast<double>(t);
      st(0, t) = static_cast<double>(e) * 1000.0 + static_cast<double>(t);
    }
    if (e % 2 == 0) succ.back() = 1;
    ds.add_episode(obs, act, rew, st, succ);
  }
  return ds;
}

}  // namespace plare_test

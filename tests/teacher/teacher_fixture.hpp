// SPDX-License-Identifier: MIT
#pragma once

#include <plare/core/sampling.hpp>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>

namespace plare_test {
/// Point-mass behaviour data: half expert, half biased, with action noise.
inline const plare::trajectory_dataset<double>& point_mass_data() {
  static const auto ds = [] {
    plare::task_registry reg;
    plare::register_point_mass(reg);
    auto env = reg.find("point-mass").make_environment({});
    plare::behaviour_options opt;
    opt.episodes = 300;
    opt.mix = {{"expert", 0.5}, {"biased", 0.5}};
    opt.noise = 0.3;
    plare::rng g(2024);
    return plare::generate_dataset(reg.find("point-mass"), env, opt, g);
  }();
  return ds;
}
}  // namespace plare_test

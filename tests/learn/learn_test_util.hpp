// SPDX-License-Identifier: MIT
// Helpers for the learning tests: point-mass behaviour data and oracle labels.
#pragma once

#include <plare/core/preference.hpp>
#include <plare/core/sampling.hpp>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/train/batch.hpp>
#include <vector>

namespace plare_test {

/// Point-mass behaviour data: episodes of the expert or the biased policy (50/50), with noise.
template <plare::Real S>
plare::trajectory_dataset<S> point_mass_data(plare::index episodes, std::uint64_t seed, double noise = 0.3) {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options opt;
  opt.episodes = episodes;
  opt.mix = {{"expert", 0.5}, {"biased", 0.5}};
  opt.noise = noise;
  plare::rng g(seed);
  return plare::generate_dataset<S>(task, env, opt, g);
}

/// The oracle's score of a segment: agreement with the expert, -sum_t |a_t - expert(s_t)|^2.
template <plare::Real S>
double expert_agreement(const plare::trajectory_dataset<S>& ds, const plare::segment_ref& s) {
  const plare::index begin = ds.episode(s.episode).begin + s.start;
  double score = 0;
  plare::vector<double> e(2);
  for (plare::index t = 0; t < s.length; ++t) {
    const plare::vector<double> o = ds.observations().col(begin + t).template cast<double>();
    plare::point_mass_expert(o, e);
    score -= (ds.actions().col(begin + t).template cast<double>() - e).squaredNorm();
  }
  return score;
}

/// `count` CPL-layout pairs of `length`-step segments labelled by the oracle; a fraction `flip`
/// of the labels (chosen at random) is inverted.
template <plare::Real S>
plare::preference_dataset oracle_labels(const plare::trajectory_dataset<S>& ds, plare::index count,
                                        plare::index length, std::uint64_t seed, double flip = 0.0) {
  plare::rng g(seed);
  plare::preference_dataset p;
  for (const auto& pair : plare::sample_cpl_pairs(ds, count, length, g)) {
    const double a = expert_agreement(ds, pair.first), b = expert_agreement(ds, pair.second);
    plare::label l = b > a ? plare::label::second() : plare::label::first();
    if (a == b) l = plare::label::equal();
    if (flip > 0 && plare::bernoulli(g, flip) && !l.is_equal())
      l = l == plare::label::first() ? plare::label::second() : plare::label::first();
    p.records.push_back({pair, l, "oracle", ""});
  }
  return p;
}

}  // namespace plare_test

// SPDX-License-Identifier: MIT
// Helpers for the learning tests: point-mass behaviour data and oracle labels.
#pragma once

#include <plare/core/preference.hpp>
#include <plare/core/sampling.hpp>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/teacher/oracle.hpp>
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

/// `count` CPL-layout pairs of `length`-step segments labelled by the oracle (agreement with the expert); a fraction `flip`
/// of the labels (chosen at random) is inverted.
template <plare::Real S>
plare::preference_dataset oracle_labels(const plare::trajectory_dataset<S>& ds, plare::index count,
                                        plare::index length, std::uint64_t seed, double flip = 0.0) {
  // the lead's oracle: score = agreement with the scripted expert, -sum_t |a_t - expert(s_t)|^2
  const auto expert = [](plare::const_vector_ref<double> o, plare::vector_ref<double> a) { plare::point_mass_expert(o, a); };
  const plare::oracle_teacher oracle(plare::reference_agreement{expert, std::string("expert")});
  plare::rng g(seed);
  plare::preference_dataset p;
  for (const auto& pair : plare::sample_cpl_pairs(ds, count, length, g)) {
    const plare::segment_view<S> a(ds, pair.first), b(ds, pair.second);
    plare::label l = *oracle.label(a, b, g).value;
    if (flip > 0 && plare::bernoulli(g, flip) && !l.is_equal())
      l = l == plare::label::first() ? plare::label::second() : plare::label::first();
    p.records.push_back({pair, l, "oracle", ""});
  }
  return p;
}

}  // namespace plare_test

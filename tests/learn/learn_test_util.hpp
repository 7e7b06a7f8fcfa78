// SPDX-License-Identifier: MIT
// Helpers for the learning tests: point-mass behaviour data and oracle labels.
#pragma once

#include <plare/core/preference.hpp>
#include <plare/core/sampling.hpp>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/teacher/oracle.hpp>
#include <plare/train/batch.hpp>
#include <algorithm>
#include <vector>

namespace plare_test {

/// Point-mass behaviour data: episodes of the expert or the biased policy (50/50), with noise.
template <plare::Real S>
plare::trajectory_dataset<S> point_mass_data(plare::index episodes, std::uint64_t seed,
                                             double noise = 0.3) {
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

/// `count` CPL-layout pairs of `length`-step segments labelled by the oracle (agreement with the
/// expert); a fraction `flip` of the labels (chosen at random) is inverted.
template <plare::Real S>
plare::preference_dataset oracle_labels(const plare::trajectory_dataset<S>& ds, plare::index count,
                                        plare::index length, std::uint64_t seed,
                                        double flip = 0.0) {
  // the lead's oracle: score = agreement with the scripted expert, -sum_t |a_t - expert(s_t)|^2
  const auto expert = [](plare::const_vector_ref<double> o, plare::vector_ref<double> a) {
    plare::point_mass_expert(o, a);
  };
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

/// A constructed dataset in the regime of issue 25: D = 6 uniform observations, A = 4 actions
/// a = clip(tanh(W o) + noise * N(0, 1)) with a fixed W, like drawer-open's default data (noise
/// 1.4: CPL's per-step log-likelihood -||mu - a||^2 is about -2.3 there). Task "constructed".
template <plare::Real S>
plare::trajectory_dataset<S> noisy_linear_data(plare::index episodes, plare::index length,
                                               double noise, std::uint64_t seed) {
  plare::rng g(seed);
  plare::trajectory_dataset<S> ds(6, 4, 0, true);
  plare::matrix<double> w(4, 6);
  plare::rng gw(12345);
  for (plare::index i = 0; i < w.size(); ++i) w.data()[i] = plare::uniform(gw, -1.0, 1.0);
  for (plare::index e = 0; e < episodes; ++e) {
    plare::matrix<S> obs(6, length), act(4, length);
    plare::matrix<S> rew = plare::matrix<S>::Zero(1, length);
    for (plare::index t = 0; t < length; ++t) {
      plare::vector<double> o(6);
      for (plare::index i = 0; i < 6; ++i) o[i] = plare::uniform(g, -1.0, 1.0);
      const plare::vector<double> mu = (w * o).array().tanh().matrix();
      obs.col(t) = o.cast<S>();
      for (plare::index i = 0; i < 4; ++i)
        act(i, t) = static_cast<S>(std::clamp(mu[i] + noise * plare::normal(g), -1.0, 1.0));
      rew(0, t) = static_cast<S>(-(act.col(t).template cast<double>() - mu).squaredNorm());
    }
    ds.add_episode(obs, act, rew, plare::matrix<double>(0, length),
                   std::vector<std::uint8_t>(static_cast<std::size_t>(length), 0));
  }
  ds.task = "constructed";
  return ds;
}

/// `count` pairs of `length`-step segments labelled by their return (the segment whose actions
/// stay closer to tanh(W o) is preferred).
template <plare::Real S>
plare::preference_dataset return_labels(const plare::trajectory_dataset<S>& ds, plare::index count,
                                        plare::index length, std::uint64_t seed) {
  plare::rng g(seed);
  plare::preference_dataset p;
  for (const auto& pair : plare::sample_cpl_pairs(ds, count, length, g)) {
    auto ret = [&](const plare::segment_ref& s) {
      return ds.rewards()
          .middleCols(ds.episode(s.episode).begin + s.start, s.length)
          .template cast<double>()
          .sum();
    };
    const double r1 = ret(pair.first), r2 = ret(pair.second);
    p.records.push_back(
        {pair, r2 > r1 ? plare::label::second() : plare::label::first(), "return", ""});
  }
  return p;
}

}  // namespace plare_test

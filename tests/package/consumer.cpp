// SPDX-License-Identifier: MIT
// A robot-controller-style consumer: generate data, save, load, label with the oracle.
#include <cstdio>
#include <plare/core/sampling.hpp>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/teacher/oracle.hpp>

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 3;
  plare::rng g(1);
  const auto ds = plare::generate_dataset<float>(reg.find("point-mass"), env, opt, g);
  plare::io::save_dataset(argv[1], ds);
  const auto back = plare::io::load_dataset<float>(argv[1]);
  plare::oracle_teacher<plare::partial_return> oracle(plare::partial_return{});
  const auto pairs = plare::sample_uniform_pairs(back, 4, 10, g);
  const auto r = oracle.label(plare::segment_view<float>(back, pairs[0].first),
                              plare::segment_view<float>(back, pairs[0].second), g);
  if (!r.ok() || back.episode_count() != 3) return 1;
  std::printf("consumer ok: %ld episodes\n", static_cast<long>(back.episode_count()));
  return 0;
}

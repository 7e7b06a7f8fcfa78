// SPDX-License-Identifier: MIT
// `plare label`: sample segment pairs and label them with a teacher.
#include <plare/io/dataset_io.hpp>
#include <plare/teacher/oracle.hpp>

#include "cli.hpp"
#include "tasks.hpp"
#include "teachers.hpp"

namespace {

struct label_options {
  std::string dataset;
  long long pairs = 0;
  long long segment_length = 64;
  std::string layout = "uniform";
  std::uint64_t seed = 0;
  std::string out;
  plare_cli::teacher_options teacher;
};

plare_cli::summary run(const label_options& o) {
  const auto ds = plare::io::load_dataset<double>(o.dataset);
  plare::rng g(o.seed);
  const auto pairs = o.layout == "cpl" ? plare::sample_cpl_pairs(ds, o.pairs, o.segment_length, g)
                                       : plare::sample_uniform_pairs(ds, o.pairs, o.segment_length, g);
  nlohmann::json settings = {{"dataset", o.dataset}, {"pairs", o.pairs}, {"segment_length", o.segment_length},
                             {"layout", o.layout},   {"seed", o.seed}};
  auto teacher = plare_cli::make_teacher(o.teacher, ds, o.segment_length, o.seed, plare_cli::tasks(), settings);
  settings["teacher_name"] = teacher.name();

  plare::preference_dataset prefs;
  prefs.source_dataset = o.dataset;
  plare::agreement agree;
  const bool truth = ds.has_rewards();
  plare::index failures = 0;
  plare_cli::progress bar("label", o.pairs);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const plare_cli::segment a(ds, pairs[i].first), b(ds, pairs[i].second);
    auto pair_rng = plare::rng::stream(o.seed, i);
    const auto r = teacher.label(a, b, pair_rng);
    if (!r.ok()) {
      ++failures;
      continue;
    }
    prefs.records.push_back({pairs[i], *r.value, teacher.name(), r.raw});
    if (truth) {
      const double ra = plare::partial_return{}(a), rb = plare::partial_return{}(b);
      agree.add(*r.value, plare::oracle_teacher<plare::partial_return>::compare(ra, rb, 0.0));
    }
    bar.update(static_cast<long long>(i) + 1);
  }
  bar.finish();
  prefs.settings_json = settings.dump();
  plare::io::save_preferences(o.out, prefs);
  const auto c = prefs.counts();
  plare_cli::say("labelled " + std::to_string(c.total()) + " pairs with " + teacher.name() + ": first " +
                 std::to_string(c.first) + ", second " + std::to_string(c.second) + ", equal " + std::to_string(c.equal) +
                 " (" + std::to_string(100.0 * c.equal_rate()).substr(0, 5) + "%), failures " + std::to_string(failures));
  if (truth)
    plare_cli::say("agreement with the true returns: " + std::to_string(100.0 * agree.accuracy()).substr(0, 5) +
                   "% of non-equal labels");
  nlohmann::json s = {{"command", "label"}, {"out", o.out}, {"teacher", teacher.name()}, {"labels", c.total()},
                      {"first", c.first},   {"second", c.second}, {"equal", c.equal},   {"equal_rate", c.equal_rate()},
                      {"failures", failures}};
  if (truth) s["agreement_with_return"] = agree.accuracy();
  return s;
}

plare_cli::registrar reg{{"label", "sample segment pairs from a dataset and label them with a teacher", [](CLI::App& app) {
                            auto o = std::make_shared<label_options>();
                            app.add_option("--dataset", o->dataset, "trajectory dataset directory")->required();
                            app.add_option("--pairs", o->pairs, "number of pairs to label")->required()->check(CLI::PositiveNumber);
                            app.add_option("--segment-length", o->segment_length, "steps per segment (PLARE: 64)")
                                ->check(CLI::PositiveNumber);
                            app.add_option("--layout", o->layout, "uniform random pairs, or cpl (segment i vs i + N)")
                                ->check(CLI::IsMember({"uniform", "cpl"}));
                            app.add_option("--seed", o->seed, "random seed")->required();
                            app.add_option("--out", o->out, "output preference dataset directory")->required();
                            plare_cli::add_teacher_options(app, o->teacher);
                            return [o] { return run(*o); };
                          }}};
}  // namespace

// SPDX-License-Identifier: MIT
// Teacher selection for the program: options, construction, calibration.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <plare/core/sampling.hpp>
#include <plare/env/any_environment.hpp>
#include <plare/teacher/any_teacher.hpp>
#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>
#include <plare/teacher/regret.hpp>
#include <string>

namespace plare_cli {

using segment = plare::segment_view<double>;

/// A score chosen at run time (the oracle's callable).
struct dynamic_score {
  std::function<double(const segment&)> f;
  std::string label;
  /// Scores that cost work per state (regret) compute it for these pairs on worker threads.
  std::function<void(std::span<const plare::pair_ref>)> prefetch;
  /// Their cost so far, for the summary.
  std::function<nlohmann::json()> stats;
  double operator()(const segment& s) const { return f(s); }
  std::string name() const { return label; }
};

struct teacher_options {
  std::string teacher = "oracle";  ///< oracle | noisy
  std::string score = "return";    ///< return | expert | regret
  double value_discount = 0.99;    ///< regret: discount of the expert's rollout value
  double tolerance = 0.0;
  double accuracy = -1;            ///< with equal_rate: calibrate the noisy teacher to these
  double equal_rate = -1;
  double temperature = 0.0;
  double equal_threshold = 0.0;
  double flip = 0.0;
  double position_bias = 0.0;
  long long calibration_pairs = 5000;
  std::string equal_model = "gap";  ///< gap | random | mix (noisy, calibrated)
  /// Set by make_teacher: the score's cost so far (regret's rollouts), for the summary.
  mutable std::function<nlohmann::json()> score_stats;
};

inline void add_teacher_options(CLI::App& app, teacher_options& o) {
  app.add_option("--teacher", o.teacher, "oracle (ground truth) or noisy (VLM-like errors)")
      ->check(CLI::IsMember({"oracle", "noisy"}));
  app.add_option("--score", o.score,
                 "oracle score: return (sum of true rewards), expert (agreement with the task's expert) or regret "
                 "(CPL's: return + V(last) - V(first), V by rolling the expert out from the stored state)")
      ->check(CLI::IsMember({"return", "expert", "regret"}));
  app.add_option("--value-discount", o.value_discount, "regret: discount of the expert's rollout value")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--tolerance", o.tolerance, "oracle: score differences up to this are equal")->check(CLI::NonNegativeNumber);
  app.add_option("--accuracy", o.accuracy, "noisy: calibrate to this accuracy on non-equal labels (e.g. 0.7002)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--equal-rate", o.equal_rate, "noisy: calibrate to this share of equal labels (e.g. 0.0303)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--temperature", o.temperature, "noisy: Bradley-Terry temperature on the score difference")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--equal-threshold", o.equal_threshold, "noisy: |score difference| below this is equal")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--flip", o.flip, "noisy: probability of flipping a label")->check(CLI::Range(0.0, 1.0));
  app.add_option("--position-bias", o.position_bias, "noisy: in [-1, 1], probability of answering first (<0) or second (>0)")
      ->check(CLI::Range(-1.0, 1.0));
  app.add_option("--equal-model", o.equal_model,
                 "noisy, calibrated: equal labels on the smallest true gaps (gap), on random pairs (random), or half each (mix)")
      ->check(CLI::IsMember({"gap", "random", "mix"}));
  app.add_option("--calibration-pairs", o.calibration_pairs, "noisy: pairs sampled to calibrate on")
      ->check(CLI::PositiveNumber);
}

/// The oracle's score for `o.score` on a dataset of task `task_name`.
inline dynamic_score make_score(const teacher_options& o, const plare::trajectory_dataset<double>& ds,
                                const plare::task_registry& tasks) {
  if (o.score == "return") {
    if (!ds.has_rewards()) throw plare::config_error("--score", "return needs a dataset with rewards");
    return {[](const segment& s) { return plare::partial_return{}(s); }, "return", {}, {}};
  }
  if (ds.task.empty())
    throw plare::config_error("--score", o.score + " needs the dataset's task name, and its manifest has none");
  if (o.score == "regret") {
    if (!ds.has_rewards()) throw plare::usage_error("--score", "regret needs a dataset with rewards");
    const auto& task = tasks.find(ds.task);
    plare::task_options topt;  // the horizon the data were made with: V runs to the episode's end
    const auto gen = nlohmann::json::parse(ds.generator_json, nullptr, false);
    if (gen.is_object() && gen.contains("episode_length")) topt.episode_length = gen["episode_length"].get<plare::index>();
    auto value = std::make_shared<const plare::rollout_value<double>>(
        ds, [&task, topt] { return task.make_environment(topt); }, task.policies.at("expert"), o.value_discount);
    plare::regret_score<double> score{value};
    dynamic_score d{[score](const segment& s) { return score(s); }, "regret", {}, {}};
    d.prefetch = [value](std::span<const plare::pair_ref> pairs) { value->prefetch(value->segment_ends(pairs)); };
    d.stats = [value] {
      const auto st = value->stats();
      return nlohmann::json{{"rollouts", st.rollouts}, {"rollout_steps", st.steps}, {"cache_hits", st.hits},
                            {"rollout_seconds", st.seconds}};
    };
    return d;
  }
  const auto& task = tasks.find(ds.task);
  auto env = std::make_shared<plare::any_environment>(task.make_environment({}));
  auto expert = std::make_shared<plare::scripted_policy>(task.policies.at("expert")(*env));
  auto ref = [expert](plare::const_vector_ref<double> obs, plare::vector_ref<double> a) { expert->act(obs, a); };
  return {[ref](const segment& s) { return plare::reference_agreement<decltype(ref)>{ref, "expert"}(s); },
          "agreement(expert)", {}, {}};
}

/// Builds the teacher; `settings` receives everything that defines it (stored with the labels).
inline plare::any_teacher<segment> make_teacher(const teacher_options& o, const plare::trajectory_dataset<double>& ds,
                                                plare::index segment_length, std::uint64_t seed,
                                                const plare::task_registry& tasks, nlohmann::json& settings) {
  plare::oracle_teacher<dynamic_score> oracle(make_score(o, ds, tasks), o.tolerance);
  o.score_stats = oracle.scorer().stats;
  settings["teacher"] = o.teacher;
  settings["score"] = o.score;
  settings["tolerance"] = o.tolerance;
  if (o.score == "regret") settings["value_discount"] = o.value_discount;
  if (o.teacher == "oracle") return plare::any_teacher<segment>(std::move(oracle));
  plare::noise_model m;
  m.temperature = o.temperature;
  m.equal_threshold = o.equal_threshold;
  m.flip = o.flip;
  m.position_bias = o.position_bias;
  if ((o.accuracy >= 0) != (o.equal_rate >= 0))
    throw plare::config_error(o.accuracy >= 0 ? "--equal-rate" : "--accuracy",
                              "calibration needs both --accuracy and --equal-rate");
  if (o.accuracy >= 0) {
    // calibrate on pairs drawn from their own stream, apart from the pairs being labelled
    auto g = plare::rng::stream(seed, 0xCA11B4A7E);
    const auto pairs = plare::sample_uniform_pairs(ds, o.calibration_pairs, segment_length, g);
    if (oracle.scorer().prefetch) oracle.scorer().prefetch(pairs);
    const auto d = plare::score_differences(oracle, ds, std::span<const plare::pair_ref>(pairs));
    const auto em = plare::parse_equal_label_model(o.equal_model, "--equal-model");
    m = plare::calibrate_noise(d, o.accuracy, o.equal_rate, o.flip, o.position_bias, em);
    settings["calibrated_to"] = {{"accuracy", o.accuracy}, {"equal_rate", o.equal_rate}, {"pairs", o.calibration_pairs}};
    // gap, the model stores made before the option have, is recorded by its absence
    if (em != plare::equal_label_model::gap) settings["equal_model"] = o.equal_model;
  } else if (o.equal_model != "gap") {
    throw plare::usage_error("--equal-model", "needs --accuracy and --equal-rate (it is a calibration)");
  }
  settings["noise"] = {{"temperature", m.temperature}, {"equal_threshold", m.equal_threshold}, {"flip", m.flip},
                       {"position_bias", m.position_bias}};
  if (m.equal_probability > 0) settings["noise"]["equal_probability"] = m.equal_probability;
  return plare::any_teacher<segment>(plare::noisy_teacher<plare::oracle_teacher<dynamic_score>>(std::move(oracle), m));
}

}  // namespace plare_cli

// SPDX-License-Identifier: MIT
// `plare report`: CPL's reporting protocol over several training runs (one per seed).
#include <filesystem>
#include <fstream>
#include <plare/eval/evaluate.hpp>

#include "cli.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::report_cmd {
namespace fs = std::filesystem;

struct report_options {
  std::vector<std::string> runs;
  long long window = 8;
  std::string metric = "success_rate";
};

/// (steps, values) of one run's evaluations.jsonl.
std::pair<std::vector<plare::index>, std::vector<double>> read_curve(const std::string& run,
                                                                     const std::string& metric) {
  const fs::path file = fs::path(run) / "evaluations.jsonl";
  if (!fs::exists(file))
    throw plare::data_error(file.string(), "",
                            "file is missing (train with --eval-every K to make it)");
  std::ifstream in(file);
  std::vector<plare::index> steps;
  std::vector<double> values;
  std::size_t line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (line.empty()) continue;
    try {
      const auto j = nlohmann::json::parse(line);
      steps.push_back(j.at("step").get<plare::index>());
      values.push_back(j.at(metric).get<double>());
    } catch (const nlohmann::json::exception& e) {
      throw plare::data_error(file.string(), metric,
                              "line " + std::to_string(line_no) + ": " + e.what());
    }
  }
  return {steps, values};
}

plare_cli::summary run(const report_options& o) {
  std::vector<std::vector<double>> curves;
  std::vector<plare::index> steps;
  for (const auto& r : o.runs) {
    auto [s, v] = read_curve(r, o.metric);
    if (curves.empty()) steps = s;
    // runs stopped at different points are compared over their common evaluation points
    const auto n = std::min(steps.size(), s.size());
    if (!std::equal(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(n), steps.begin()))
      throw plare::usage_error("--runs",
                               r + " was evaluated at other steps than " + o.runs.front());
    steps.resize(n);
    for (auto& c : curves) c.resize(n);
    v.resize(n);
    curves.push_back(std::move(v));
  }
  const auto rep = plare::cpl_report(curves, o.window);
  const plare::index end_step = steps[static_cast<std::size_t>(rep.argmax + o.window - 1)];
  char text[256];
  std::snprintf(text, sizeof text,
                "%s over %zu runs, window %lld: max %.4f +- %.4f (window ending at step %lld)",
                o.metric.c_str(), curves.size(), o.window, rep.max_mean, rep.std_at_max,
                static_cast<long long>(end_step));
  plare_cli::say(text);
  return {{"command", "report"},         {"metric", o.metric},          {"runs", o.runs.size()},
          {"window", o.window},          {"max", rep.max_mean},         {"std", rep.std_at_max},
          {"window_end_step", end_step}, {"mean_curve", rep.mean_curve}};
}

plare_cli::registrar reg{
    {"report", "CPL's reporting protocol: per-run moving average, mean over runs, max over time",
     [](CLI::App& app) {
       auto o = std::make_shared<report_options>();
       app.add_option("--runs", o->runs, "training output directories, one per seed")
           ->required()
           ->expected(1, -1);
       app.add_option("--window", o->window,
                      "moving-average window in evaluation points (paper: 8)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--metric", o->metric, "success_rate or mean_return")
           ->check(CLI::IsMember({"success_rate", "mean_return"}))
           ->capture_default_str();
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::report_cmd

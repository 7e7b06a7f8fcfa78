// SPDX-License-Identifier: MIT
// `plare info`: what a dataset (trajectories or preferences) holds.
#include <filesystem>
#include <plare/io/dataset_io.hpp>

#include "cli.hpp"
#include "datasets.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::info_cmd {

std::uintmax_t directory_bytes(const std::filesystem::path& dir) {
  std::uintmax_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file()) n += e.file_size();
  return n;
}

plare_cli::summary run(const std::string& path) {
  namespace fs = std::filesystem;
  if (plare_cli::is_dataset_file(path))
    return plare_cli::describe_dataset_file(path);  // CPL / PLARE .npz
  const fs::path dir(path);
  const auto manifest = dir / "manifest.json";
  if (!fs::exists(manifest))
    throw plare::data_error(manifest.string(), "", "file is missing (not a plare dataset)");
  std::ifstream in(manifest);
  std::string format;
  try {
    format = nlohmann::json::parse(in).value("format", "");
  } catch (const nlohmann::json::exception& e) {
    throw plare::data_error(manifest.string(), "", std::string("not valid JSON: ") + e.what());
  }
  const auto bytes = directory_bytes(dir);
  if (format == "plare.preferences") {
    const auto p = plare::io::load_preferences(dir);
    const auto c = p.counts();
    plare_cli::say(path + ": preference dataset, " + std::to_string(p.size()) + " pairs (first " +
                   std::to_string(c.first) + ", second " + std::to_string(c.second) + ", equal " +
                   std::to_string(c.equal) + "), source " + p.source_dataset + ", " +
                   std::to_string(bytes) + " bytes");
    return {{"command", "info"},
            {"format", format},
            {"pairs", p.size()},
            {"first", c.first},
            {"second", c.second},
            {"equal", c.equal},
            {"source_dataset", p.source_dataset},
            {"bytes", bytes}};
  }
  const auto ds = plare::io::load_dataset<double>(dir);
  plare_cli::say(path + ": " + (ds.task.empty() ? std::string("?") : ds.task) + ", " +
                 std::to_string(ds.episode_count()) + " episodes, " +
                 std::to_string(ds.step_count()) + " steps, observation " +
                 std::to_string(ds.observation_dim()) + ", action " +
                 std::to_string(ds.action_dim()) + ", state " + std::to_string(ds.state_dim()) +
                 ", success " + std::to_string(100.0 * ds.success_rate()).substr(0, 5) + "%, " +
                 std::to_string(bytes) + " bytes");
  auto summary = plare::io::describe_dataset(ds);
  summary["command"] = "info";
  summary["format"] = "plare.trajectories";
  summary["bytes"] = bytes;
  return summary;
}

plare_cli::registrar reg{{"info", "describe a trajectory or preference dataset", [](CLI::App& app) {
                            auto path = std::make_shared<std::string>();
                            app.add_option("--dataset", *path,
                                           "dataset directory, or a CPL / PLARE .npz segment file")
                                ->required();
                            return [path] { return run(*path); };
                          }}};
}  // namespace plare_cli::info_cmd

// SPDX-License-Identifier: MIT
/// @file hdf5/minari.hpp
/// @brief Minari (0.4 / 0.5) and D4RL HDF5 datasets in and out of plare's trajectory dataset.
///
/// Minari: a folder with `data/main_data.hdf5` holding groups `episode_{i}` (attributes `id`,
/// `total_steps`, optional `seed`; datasets `observations` (T + 1, D), `actions` (T, A),
/// `rewards`, `terminations`, `truncations` (T,), group `infos/`), plus `data/metadata.json`
/// (0.5; 0.4 kept the same metadata as attributes of the file's root). D4RL: one flat file with
/// `observations` (N, D), `actions` (N, A), `rewards`, `terminals` and (newer files) `timeouts`
/// (N,), optional `next_observations`; its episodes end at a terminal or a timeout.
///
/// An imported episode keeps its first T observations as plare's observations and its
/// observations 1..T as the extra array `next_observations`, so the (T+1)-th observation is
/// there again when it is exported to Minari. Success comes from `infos/success` when the file
/// has it (0 otherwise). Neither format has simulator states of plare's tasks: the dataset says
/// it cannot be rendered, so VLM teachers refuse it while oracle and noisy teachers label it.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/hdf5/hdf5.hpp"
#include "plare/io/durable.hpp"

PLARE_BEGIN_NAMESPACE
namespace hdf5 {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Why a VLM teacher cannot label an imported Minari or D4RL dataset.
inline constexpr const char* hdf5_not_renderable =
    "it was imported from an HDF5 dataset (Minari or D4RL), which stores observations but no "
    "simulator states of "
    "plare's task models, so nothing can be rendered; use an oracle or noisy teacher";

namespace detail {
inline std::string import_generator(const std::string& format, const std::string& path,
                                    const std::string& id) {
  return nlohmann::json{{"imported_from", {{"format", format}, {"path", path}, {"dataset_id", id}}},
                        {"renderable", false},
                        {"not_renderable_because", hdf5_not_renderable}}
      .dump();
}

/// (T, dims...) as (T, D) with D the product of the trailing dimensions (1 for (T,)).
inline std::int64_t flat_dim(const std::vector<std::int64_t>& shape) {
  std::int64_t d = 1;
  for (std::size_t i = 1; i < shape.size(); ++i) d *= shape[i];
  return d;
}

template <class T>
void require_finite_h5(const std::vector<T>& v, const std::string& file, const std::string& path) {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) [[unlikely]]
      throw data_error(file, path,
                       "non-finite value " + std::to_string(v[i]) + " at flat index " +
                           std::to_string(i) + " (plare trains only on finite numbers)");
}

inline std::string sanitized_id(std::string s) {
  for (auto& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) c = '-';
  return s.empty() ? std::string("dataset") : s;
}
}  // namespace detail

/// Reads a Minari dataset: its folder, its `data` folder, or `main_data.hdf5` itself.
/// @throws data_error naming the file and the group or dataset path.
template <Real Scalar>
trajectory_dataset<Scalar> read_minari(const std::filesystem::path& input) {
  namespace fs = std::filesystem;
  fs::path file = input;
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    file = fs::exists(input / "data" / "main_data.hdf5", ec) ? input / "data" / "main_data.hdf5"
                                                             : input / "main_data.hdf5";
    if (!fs::exists(file, ec))
      throw data_error((input / "data" / "main_data.hdf5").string(), "",
                       "file is missing (not a Minari dataset folder)");
  }
  const h5_reader h(file);
  std::string dataset_id;
  const fs::path meta = file.parent_path() / "metadata.json";
  if (fs::exists(meta, ec)) {
    std::ifstream in(meta);
    try {
      const auto j = nlohmann::json::parse(in);
      if (j.is_object()) dataset_id = j.value("dataset_id", std::string());
    } catch (const nlohmann::json::exception& e) {
      throw data_error(meta.string(), "", std::string("not valid JSON: ") + e.what());
    }
  } else if (auto a = h.string_attribute("/", "dataset_id")) {
    dataset_id = *a;  // Minari 0.4: the metadata are attributes of the root
  }
  // the episode groups, in the order of their number
  std::vector<std::pair<long long, std::string>> episodes;
  for (const auto& name : h.children("/")) {
    if (name.rfind("episode_", 0) != 0) continue;
    const std::string num = name.substr(8);
    if (num.empty() || num.find_first_not_of("0123456789") != std::string::npos)
      throw data_error(h.file(), "/" + name, "is not named episode_<number>");
    episodes.emplace_back(std::stoll(num), name);
  }
  std::sort(episodes.begin(), episodes.end());
  if (episodes.empty())
    throw data_error(h.file(), "/", "holds no episode_{i} groups (not a Minari main_data.hdf5)");

  trajectory_dataset<Scalar> ds;
  matrix<Scalar> next_all;
  std::vector<Scalar> next;
  bool first = true;
  for (const auto& [num, name] : episodes) {
    const std::string g = "/" + name;
    if (!h.is_group(g)) throw data_error(h.file(), g, "is not a group");
    const auto obs = h.read<Scalar>(g + "/observations");
    if (obs.shape.empty() || obs.shape[0] < 2)
      throw data_error(h.file(), g + "/observations",
                       "has shape " + io::detail::shape_string(obs.shape) +
                           ", expected (T + 1, dim) with T >= 1 steps");
    const std::int64_t T = obs.shape[0] - 1, D = detail::flat_dim(obs.shape);
    const auto act = h.read<Scalar>(g + "/actions");
    if (act.shape.empty() || act.shape[0] != T)
      throw data_error(h.file(), g + "/actions",
                       "has shape " + io::detail::shape_string(act.shape) + ", expected (" +
                           std::to_string(T) + ", dim): one action per step, T = " +
                           std::to_string(T) + " (observations has T + 1 rows)");
    const std::int64_t A = detail::flat_dim(act.shape);
    const auto rew = h.read<Scalar>(g + "/rewards", {T});
    h.read<std::int64_t>(g + "/terminations", {T});
    h.read<std::int64_t>(g + "/truncations", {T});
    if (auto steps = h.int_attribute(g, "total_steps"); steps && *steps != T)
      throw data_error(
          h.file(), g + "@total_steps",
          "is " + std::to_string(*steps) + ", the episode has " + std::to_string(T) + " steps");
    detail::require_finite_h5(obs.data, h.file(), g + "/observations");
    detail::require_finite_h5(act.data, h.file(), g + "/actions");
    detail::require_finite_h5(rew.data, h.file(), g + "/rewards");
    std::vector<std::uint8_t> success(static_cast<std::size_t>(T), 0);
    if (h.exists(g + "/infos/success") && !h.is_group(g + "/infos/success")) {
      const auto s = h.read<std::int64_t>(g + "/infos/success", {T});
      for (std::size_t t = 0; t < success.size(); ++t) success[t] = s.data[t] != 0;
    }
    if (first) {
      ds = trajectory_dataset<Scalar>(D, A, 0, true);
      first = false;
    } else if (D != ds.observation_dim() || A != ds.action_dim()) {
      throw data_error(h.file(), g,
                       "has observation " + std::to_string(D) + " and action " + std::to_string(A) +
                           " dimensions, the first episode " +
                           std::to_string(ds.observation_dim()) + " and " +
                           std::to_string(ds.action_dim()));
    }
    const Eigen::Map<const matrix<Scalar>> o(obs.data.data(), D, T + 1);
    ds.add_episode(o.leftCols(T), Eigen::Map<const matrix<Scalar>>(act.data.data(), A, T),
                   Eigen::Map<const matrix<Scalar>>(rew.data.data(), 1, T).transpose(),
                   matrix<double>(0, 0), success);
    next.insert(next.end(), obs.data.begin() + D, obs.data.end());
  }
  ds.extras()["next_observations"] =
      Eigen::Map<const matrix<Scalar>>(next.data(), ds.observation_dim(), ds.step_count());
  ds.task = dataset_id;
  ds.generator_json = detail::import_generator("minari", file.string(), dataset_id);
  return ds;
}

/// Reads a D4RL file; episodes end at a terminal or a timeout (the last one at the file's end).
template <Real Scalar>
trajectory_dataset<Scalar> read_d4rl(const std::filesystem::path& file) {
  const h5_reader h(file);
  const auto obs = h.read<Scalar>("/observations");
  if (obs.shape.empty() || obs.shape[0] < 1)
    throw data_error(
        h.file(), "/observations",
        "has shape " + io::detail::shape_string(obs.shape) + ", expected (steps, dim)");
  const std::int64_t N = obs.shape[0], D = detail::flat_dim(obs.shape);
  const auto act = h.read<Scalar>("/actions");
  if (act.shape.empty() || act.shape[0] != N)
    throw data_error(h.file(), "/actions",
                     "has shape " + io::detail::shape_string(act.shape) + ", expected (" +
                         std::to_string(N) + ", dim) like /observations");
  const std::int64_t A = detail::flat_dim(act.shape);
  const auto rew = h.read<Scalar>("/rewards", {N});
  const auto term = h.read<std::int64_t>("/terminals", {N});
  std::vector<std::int64_t> timeouts(static_cast<std::size_t>(N), 0);
  if (h.exists("/timeouts")) timeouts = h.read<std::int64_t>("/timeouts", {N}).data;
  std::optional<h5_array<Scalar>> next;
  if (h.exists("/next_observations")) next = h.read<Scalar>("/next_observations", obs.shape);
  detail::require_finite_h5(obs.data, h.file(), "/observations");
  detail::require_finite_h5(act.data, h.file(), "/actions");
  detail::require_finite_h5(rew.data, h.file(), "/rewards");
  trajectory_dataset<Scalar> ds(D, A, 0, true);
  const Eigen::Map<const matrix<Scalar>> o(obs.data.data(), D, N), a(act.data.data(), A, N),
      r(rew.data.data(), 1, N);
  std::int64_t begin = 0;
  for (std::int64_t i = 0; i < N; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (term.data[k] != 0 || timeouts[k] != 0 || i == N - 1) {
      const std::int64_t T = i + 1 - begin;
      ds.add_episode(o.middleCols(begin, T), a.middleCols(begin, T),
                     r.middleCols(begin, T).transpose(), matrix<double>(0, 0),
                     std::vector<std::uint8_t>(static_cast<std::size_t>(T), 0));
      begin = i + 1;
    }
  }
  if (next)
    ds.extras()["next_observations"] = Eigen::Map<const matrix<Scalar>>(next->data.data(), D, N);
  ds.task = h.string_attribute("/", "env_name").value_or("");
  ds.generator_json = detail::import_generator("d4rl", h.file(), ds.task);
  return ds;
}

/// `plare/<task>-v0`, a Minari dataset id (namespace/name-v<version>).
template <Real Scalar>
std::string default_minari_id(const trajectory_dataset<Scalar>& ds) {
  return "plare/" + detail::sanitized_id(ds.task) + "-v0";
}

/// How `write_minari` found the (T+1)-th observation of each episode.
enum class final_observation { next_observations, repeated };

/// Writes `ds` as the Minari dataset folder `dir` (`data/main_data.hdf5` and
/// `data/metadata.json`; the metadata also as the root's attributes, where Minari 0.4 reads
/// them). Observations and actions are float32 Box spaces, rewards float64, terminations and
/// truncations bools (the last step of each episode truncated: plare's episodes end at the
/// horizon), success as `infos/success`. The (T+1)-th observation is the extra array
/// `next_observations` when the dataset has it (imported ones do), else the last one repeated
/// (returned, and recorded in the metadata as "plare_final_observation"). Each file is written
/// durably (temporary file, fsync, rename).
template <Real Scalar>
final_observation write_minari(const std::filesystem::path& dir,
                               const trajectory_dataset<Scalar>& ds,
                               const std::string& dataset_id) {
  namespace fs = std::filesystem;
  const auto it = ds.extras().find("next_observations");
  const bool has_next = it != ds.extras().end() && it->second.rows() == ds.observation_dim();
  const index D = ds.observation_dim(), A = ds.action_dim();
  h5_writer w;
  for (index e = 0; e < ds.episode_count(); ++e) {
    const auto sp = ds.episode(e);
    const std::string g = "/episode_" + std::to_string(e);
    w.group(g);
    w.attribute(g, "id", static_cast<std::int64_t>(e));
    w.attribute(g, "total_steps", static_cast<std::int64_t>(sp.length));
    std::vector<float> obs, act;
    std::vector<double> rew;
    obs.reserve(static_cast<std::size_t>((sp.length + 1) * D));
    for (index t = sp.begin; t < sp.begin + sp.length; ++t) {
      for (index j = 0; j < D; ++j) obs.push_back(static_cast<float>(ds.observations()(j, t)));
      for (index j = 0; j < A; ++j) act.push_back(static_cast<float>(ds.actions()(j, t)));
      rew.push_back(ds.has_rewards() ? static_cast<double>(ds.rewards()(0, t)) : 0.0);
    }
    const index last = sp.begin + sp.length - 1;
    for (index j = 0; j < D; ++j)
      obs.push_back(
          static_cast<float>(has_next ? it->second(j, last) : ds.observations()(j, last)));
    w.dataset(g + "/observations", obs, {sp.length + 1, D});
    w.dataset(g + "/actions", act, {sp.length, A});
    w.dataset(g + "/rewards", rew, {sp.length});
    std::vector<std::uint8_t> term(static_cast<std::size_t>(sp.length), 0), trunc(term),
        success(term);
    trunc.back() = 1;
    for (index t = 0; t < sp.length; ++t)
      success[static_cast<std::size_t>(t)] =
          ds.step_success()[static_cast<std::size_t>(sp.begin + t)];
    w.bool_dataset(g + "/terminations", term);
    w.bool_dataset(g + "/truncations", trunc);
    w.group(g + "/infos");
    w.bool_dataset(g + "/infos/success", success);
  }
  auto box = [](index dim) {
    return nlohmann::json{{"type", "Box"},
                          {"dtype", "float32"},
                          {"shape", {dim}},
                          {"low", std::vector<double>(static_cast<std::size_t>(dim), -1e30)},
                          {"high", std::vector<double>(static_cast<std::size_t>(dim), 1e30)}}
        .dump();
  };
  nlohmann::json meta = {{"dataset_id", dataset_id},
                         {"total_episodes", ds.episode_count()},
                         {"total_steps", ds.step_count()},
                         {"data_format", "hdf5"},
                         {"observation_space", box(D)},
                         {"action_space", box(A)},
                         {"minari_version", "0.5.3"},
                         {"author", "plare"},
                         {"plare_task", ds.task},
                         {"plare_final_observation", has_next ? "next_observations" : "repeated"}};
  w.attribute("/", "dataset_id", dataset_id);
  w.attribute("/", "total_episodes", static_cast<std::int64_t>(ds.episode_count()));
  w.attribute("/", "total_steps", static_cast<std::int64_t>(ds.step_count()));
  w.attribute("/", "observation_space", box(D));
  w.attribute("/", "action_space", box(A));
  w.attribute("/", "minari_version", std::string("0.4.3"));
  w.attribute("/", "author", std::string("plare"));
  const std::string bytes = w.bytes();
  fs::create_directories(dir / "data");
  // the new folders' names durable in their parents too, not only the files inside them
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  io::default_file_system().sync_dir(parent);
  io::default_file_system().sync_dir(dir);
  io::write_file_atomic(dir / "data" / "main_data.hdf5", bytes);
  io::write_file_atomic(dir / "data" / "metadata.json", meta.dump(2) + "\n");
  return has_next ? final_observation::next_observations : final_observation::repeated;
}

}  // namespace hdf5
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file io/dataset_io.hpp
/// @brief Trajectory and preference datasets on disk.
///
/// Both are written through `io::artifact_writer` (io/durable.hpp): staged whole, fsynced,
/// switched in atomically, every file listed in the manifest with its size and CRC-32C and
/// verified on every load. Version 2 adds that list ("files"), a "generation" and the "inputs"
/// an artifact was made from; version 1 directories are still read (without verification).
///
/// Trajectory dataset directory (format "plare.trajectories", version 2):
///   manifest.json        sizes, dimensions, task, generator settings, success rate
///   observations.npy     (steps, observation_dim) float32 or float64
///   actions.npy          (steps, action_dim)
///   rewards.npy          (steps,)             when the dataset has rewards
///   states.npy           (steps, state_dim)   float64, when it has simulator states
///   success.npy          (steps,) uint8       the task's success rule after each step
///   episode_starts.npy   (episodes + 1,) int64 offsets into the step arrays
///   <extra>.npy          (steps, rows)        named extras, e.g. observations_full
/// Preference dataset directory (format "plare.preferences", version 2):
///   manifest.json        pairs, label counts, source dataset, labelling settings, and
///                        "inputs": {"dataset": {"path", "digest"}}, the digest of the
///                        trajectory dataset (states included) the pairs index into
///   pairs.npy            (pairs, 6) int64: episode, start, length of the first then second segment
///   labels.npy           (pairs,) int8: 0 first preferred, 1 second, -1 equal (PLARE's vlm_label)
///   annotations.jsonl    one {"teacher": ..., "raw": ...} object per pair, in order
/// (steps, dim) C-order arrays have exactly the bytes of plare's dim x steps column-major
/// storage, so loading is one read per array and numpy sees the natural layout.
#pragma once

#include <filesystem>
#include <fstream>
#include <span>
#include <string>

#include "plare/core/dataset.hpp"
#include "plare/core/preference.hpp"
#include "plare/io/durable.hpp"
#include "plare/io/manifest.hpp"
#include "plare/io/npy.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

inline constexpr int trajectories_format_version = 2;
inline constexpr int preferences_format_version = 2;

/// What a load saw of an artifact beside its contents: the manifest and its content digest.
struct artifact_info {
  json manifest;
  std::string digest;  ///< `artifact_digest(manifest)`; empty for version 1
};

/// Sizes, dimensions, task and success rate of `ds`: what its manifest and `plare info` report.
template <Real Scalar>
json describe_dataset(const trajectory_dataset<Scalar>& ds) {
  json extras = json::array();
  for (const auto& [name, m] : ds.extras()) extras.push_back(name);
  return {{"task", ds.task},
          {"episodes", ds.episode_count()},
          {"steps", ds.step_count()},
          {"observation_dim", ds.observation_dim()},
          {"action_dim", ds.action_dim()},
          {"state_dim", ds.state_dim()},
          {"has_rewards", ds.has_rewards()},
          {"success_rate", ds.success_rate()},
          {"extra_arrays", extras}};
}

/// Writes `ds` as the trajectory dataset `dir`, replacing any artifact there atomically (the
/// caller decides whether replacing is allowed; see the program's output rules).
template <Real Scalar>
void save_dataset(const std::filesystem::path& dir, const trajectory_dataset<Scalar>& ds,
                  file_system& fs = default_file_system()) {
  artifact_writer w(dir, fs);
  const auto T = static_cast<std::int64_t>(ds.step_count());
  auto put = [&](const std::string& name, auto span, std::vector<std::int64_t> shape) {
    using E = typename decltype(span)::element_type;
    const std::string file = (dir / (name + ".npy")).string();
    check_npy_shape(span.size(), shape, file);
    const std::string header =
        npy_header_bytes(detail::dtype_of<std::remove_cv_t<E>>(), shape, file);
    w.add(name + ".npy",
          {std::string_view(header),
           std::string_view(reinterpret_cast<const char*>(span.data()), span.size_bytes())});
  };
  put("observations",
      std::span<const Scalar>(ds.observations().data(),
                              static_cast<std::size_t>(ds.observations().size())),
      {T, ds.observation_dim()});
  put("actions",
      std::span<const Scalar>(ds.actions().data(), static_cast<std::size_t>(ds.actions().size())),
      {T, ds.action_dim()});
  if (ds.has_rewards())
    put("rewards", std::span<const Scalar>(ds.rewards().data(), static_cast<std::size_t>(T)), {T});
  if (ds.has_states())
    put("states",
        std::span<const double>(ds.states().data(), static_cast<std::size_t>(ds.states().size())),
        {T, ds.state_dim()});
  put("success", std::span<const std::uint8_t>(ds.step_success()), {T});
  std::vector<std::int64_t> offsets(ds.episode_offsets().begin(), ds.episode_offsets().end());
  put("episode_starts", std::span<const std::int64_t>(offsets),
      {static_cast<std::int64_t>(offsets.size())});
  if (ds.has_episode_ends()) {  // issue 19: optional, absent in older datasets
    const auto E = static_cast<std::int64_t>(ds.episode_count());
    put("final_observations",
        std::span<const Scalar>(ds.final_observations().data(),
                                static_cast<std::size_t>(ds.final_observations().size())),
        {E, ds.observation_dim()});
    put("terminals", std::span<const std::uint8_t>(ds.terminals()), {E});
  }
  json extras = json::object();
  for (const auto& [name, m] : ds.extras()) {
    if (m.cols() != ds.step_count())
      throw data_error((dir / (name + ".npy")).string(), name,
                       "extra array has " + std::to_string(m.cols()) + " columns for " +
                           std::to_string(T) + " steps");
    put(name, std::span<const Scalar>(m.data(), static_cast<std::size_t>(m.size())), {T, m.rows()});
    extras[name] = {{"file", name + ".npy"}, {"rows", m.rows()}};
  }
  json generator;
  try {
    generator = json::parse(ds.generator_json);
  } catch (const json::parse_error&) {
    generator = ds.generator_json;
  }
  json m = describe_dataset(ds);
  m["format"] = "plare.trajectories";
  m["format_version"] = trajectories_format_version;
  m["scalar"] = std::is_same_v<Scalar, float> ? "float32" : "float64";
  m["extras"] = extras;
  m["episode_ends"] = ds.has_episode_ends();
  m["generator"] = generator;
  w.commit(m);
}

/// Reads the dataset in `dir`, converting its arrays to Scalar. Every inconsistency (a missing
/// or truncated file, a dimension that disagrees with the manifest, offsets that do not cover
/// the steps, a size or checksum that differs from the manifest's list, a NaN or infinity in a
/// float array) is a format_error naming the file and the field (and row and column).
/// An interrupted write is recovered first (`recover_artifact`). `info` receives the manifest
/// and the content digest.
template <Real Scalar>
trajectory_dataset<Scalar> load_dataset(const std::filesystem::path& dir,
                                        artifact_info* info = nullptr) {
  recover_artifact(dir);
  const json m = read_manifest(dir, "plare.trajectories", trajectories_format_version);
  const std::string mf = (dir / "manifest.json").string();
  const auto files = manifest_files(m, mf);
  const auto entry = [&](const std::string& name) -> const file_entry* {
    if (!files) return nullptr;
    const auto it = files->find(name);
    if (it == files->end()) throw data_error(mf, "files", "does not list " + name);
    return &it->second;
  };
  const auto T = get_field<std::int64_t>(m, mf, "steps");
  const auto E = get_field<std::int64_t>(m, mf, "episodes");
  const auto D = get_field<std::int64_t>(m, mf, "observation_dim");
  const auto A = get_field<std::int64_t>(m, mf, "action_dim");
  const auto S = get_field<std::int64_t>(m, mf, "state_dim");
  const bool has_rewards = get_field<bool>(m, mf, "has_rewards");
  if (T < 0) throw data_error(mf, "steps", "is negative (" + std::to_string(T) + ")");
  if (E < 0) throw data_error(mf, "episodes", "is negative (" + std::to_string(E) + ")");
  if (D <= 0) throw data_error(mf, "observation_dim", "must be positive, is " + std::to_string(D));
  if (A <= 0) throw data_error(mf, "action_dim", "must be positive, is " + std::to_string(A));
  if (S < 0) throw data_error(mf, "state_dim", "is negative (" + std::to_string(S) + ")");
  // every episode has a step: more episodes than steps is no dataset (and E + 1 below must not
  // overflow; issue 22's fuzzer found episodes = 2^63 - 1)
  if (E > T)
    throw data_error(mf, "episodes",
                     "is " + std::to_string(E) + ", more than the " + std::to_string(T) +
                         " steps (every episode has at least one)");

  trajectory_dataset<Scalar> ds(D, A, S, has_rewards);
  auto raw = ds.raw();
  auto floats = [&]<class U>(std::vector<U>& into, const std::string& name,
                             std::vector<std::int64_t> shape) {
    into = read_npy<U>(dir / (name + ".npy"), name, shape, entry(name + ".npy")).data;
    require_finite(into, shape.size() > 1 ? shape[1] : 0, (dir / (name + ".npy")).string(), name);
  };
  floats(*raw.observations, "observations", {T, D});
  floats(*raw.actions, "actions", {T, A});
  if (has_rewards) floats(*raw.rewards, "rewards", {T});
  if (S > 0) floats(*raw.states, "states", {T, S});
  *raw.step_success =
      read_npy<std::uint8_t>(dir / "success.npy", "success", {T}, entry("success.npy")).data;
  const auto starts = read_npy<std::int64_t>(dir / "episode_starts.npy", "episode_starts", {E + 1},
                                             entry("episode_starts.npy"))
                          .data;
  const std::string sf = (dir / "episode_starts.npy").string();
  if (starts.front() != 0)
    throw data_error(sf, "episode_starts",
                     "must start at 0, starts at " + std::to_string(starts.front()));
  if (starts.back() != T)
    throw data_error(sf, "episode_starts",
                     "ends at " + std::to_string(starts.back()) + ", the manifest has " +
                         std::to_string(T) + " steps");
  raw.offsets->assign(starts.begin(), starts.end());
  raw.episode_success->clear();
  for (std::size_t e = 0; e + 1 < starts.size(); ++e) {
    if (starts[e + 1] <= starts[e])
      throw data_error(sf, "episode_starts",
                       "episode " + std::to_string(e) + " is empty or negative");
    bool any = false;
    for (auto t = starts[e]; t < starts[e + 1]; ++t)
      any = any || (*raw.step_success)[static_cast<std::size_t>(t)];
    raw.episode_success->push_back(any ? 1 : 0);
  }
  // issue 19: final observations and terminal flags; a dataset without them (written before)
  // loads with none, and its episodes count as timeouts without a next observation
  if (field_or(m, mf, "episode_ends", false)) {
    floats(*raw.final_observations, "final_observations", {E, D});
    *raw.terminals =
        read_npy<std::uint8_t>(dir / "terminals.npy", "terminals", {E}, entry("terminals.npy"))
            .data;
  }
  if (m.contains("extras")) {
    for (const auto& [name, info] : m["extras"].items()) {
      const auto rows = get_field<std::int64_t>(info, mf, "rows");
      // -1 would mean "any" to read_npy, and an Eigen map of -1 rows is undefined (fuzzer)
      if (rows <= 0)
        throw data_error(mf, "extras." + name + ".rows",
                         "must be positive, is " + std::to_string(rows));
      std::vector<Scalar> data;
      floats(data, name, {T, rows});
      npy_array<Scalar> arr{std::move(data), {T, rows}};
      ds.extras()[name] = Eigen::Map<const matrix<Scalar>>(arr.data.data(), rows, T);
    }
  }
  ds.task = field_or(m, mf, "task", std::string());
  ds.generator_json = m.contains("generator") ? m["generator"].dump() : "{}";
  if (info) *info = {m, artifact_digest(m)};
  return ds;
}

/// Writes a preference dataset as the artifact `dir`, replacing any there atomically. `inputs`
/// is recorded as the manifest's "inputs" (the program records the source dataset's digest).
inline void save_preferences(const std::filesystem::path& dir, const preference_dataset& p,
                             const json& inputs = json::object(),
                             file_system& fs = default_file_system()) {
  artifact_writer w(dir, fs);
  const auto N = static_cast<std::int64_t>(p.records.size());
  std::vector<std::int64_t> pairs;
  std::vector<std::int8_t> labels;
  pairs.reserve(static_cast<std::size_t>(N) * 6);
  for (const auto& r : p.records) {
    for (const auto& s : {r.pair.first, r.pair.second}) {
      pairs.push_back(s.episode);
      pairs.push_back(s.start);
      pairs.push_back(s.length);
    }
    labels.push_back(r.value.code());
  }
  auto put = [&](const std::string& name, auto span, std::vector<std::int64_t> shape) {
    using E = typename decltype(span)::element_type;
    const std::string header =
        npy_header_bytes(detail::dtype_of<std::remove_cv_t<E>>(), shape, (dir / name).string());
    w.add(name, {std::string_view(header),
                 std::string_view(reinterpret_cast<const char*>(span.data()), span.size_bytes())});
  };
  put("pairs.npy", std::span<const std::int64_t>(pairs), {N, 6});
  put("labels.npy", std::span<const std::int8_t>(labels), {N});
  {
    std::string lines;
    for (const auto& r : p.records)
      lines += json{{"teacher", r.teacher}, {"raw", r.raw}}.dump(-1, ' ', false,
                                                                 json::error_handler_t::replace) +
               '\n';
    w.add("annotations.jsonl", lines);
  }
  const auto c = p.counts();
  json settings;
  try {
    settings = json::parse(p.settings_json);
  } catch (const json::parse_error&) {
    settings = p.settings_json;
  }
  w.commit({{"format", "plare.preferences"},
            {"format_version", preferences_format_version},
            {"pairs", N},
            {"counts", {{"first", c.first}, {"second", c.second}, {"equal", c.equal}}},
            {"source_dataset", p.source_dataset},
            {"settings", settings},
            {"inputs", inputs}});
}

/// Reads the preference dataset in `dir`.
/// Files are verified against the manifest's list; `info` receives the manifest and digest.
inline preference_dataset load_preferences(const std::filesystem::path& dir,
                                           artifact_info* info = nullptr) {
  recover_artifact(dir);
  const json m = read_manifest(dir, "plare.preferences", preferences_format_version);
  const std::string mf = (dir / "manifest.json").string();
  const auto files = manifest_files(m, mf);
  const auto entry = [&](const std::string& name) -> const file_entry* {
    if (!files) return nullptr;
    const auto it = files->find(name);
    if (it == files->end()) throw data_error(mf, "files", "does not list " + name);
    return &it->second;
  };
  const auto N = get_field<std::int64_t>(m, mf, "pairs");
  if (N < 0) throw data_error(mf, "pairs", "is negative (" + std::to_string(N) + ")");
  const auto pairs =
      read_npy<std::int64_t>(dir / "pairs.npy", "pairs", {N, 6}, entry("pairs.npy")).data;
  const auto labels =
      read_npy<std::int64_t>(dir / "labels.npy", "labels", {N}, entry("labels.npy")).data;
  preference_dataset p;
  p.source_dataset = field_or(m, mf, "source_dataset", std::string());
  p.settings_json = m.contains("settings") ? m["settings"].dump() : "{}";
  p.records.resize(static_cast<std::size_t>(N));
  const std::string lf = (dir / "labels.npy").string();
  for (std::size_t i = 0; i < p.records.size(); ++i) {
    auto& r = p.records[i];
    const auto* q = pairs.data() + 6 * i;
    r.pair = {{q[0], q[1], q[2]}, {q[3], q[4], q[5]}};
    // range first: a cast to int would read 2^32 + 1 as the code 1
    if (labels[i] < -1 || labels[i] > 1)
      throw data_error(lf + " [" + std::to_string(i) + "]", "label",
                       "value " + std::to_string(labels[i]) + " is not 0, 1 or -1");
    r.value = label::from_code(static_cast<int>(labels[i]), lf + " [" + std::to_string(i) + "]");
  }
  const auto af = dir / "annotations.jsonl";
  if (files) verify_file(af, "annotations", *entry("annotations.jsonl"));
  if (std::filesystem::exists(af)) {
    std::ifstream in(af);
    std::string line;
    std::size_t i = 0;
    for (; std::getline(in, line); ++i) {
      if (i >= p.records.size())
        throw data_error(af.string(), "annotations",
                         "has more lines than the " + std::to_string(N) + " pairs");
      try {
        const json a = json::parse(line);
        p.records[i].teacher = a.value("teacher", std::string());
        p.records[i].raw = a.value("raw", std::string());
      } catch (const json::exception& e) {
        throw data_error(af.string(), "annotations",
                         "line " + std::to_string(i + 1) + ": " + e.what());
      }
    }
    if (i != p.records.size())
      throw data_error(af.string(), "annotations",
                       "has " + std::to_string(i) + " lines for " + std::to_string(N) + " pairs");
  }
  if (info) *info = {m, artifact_digest(m)};
  return p;
}

}  // namespace io
PLARE_END_NAMESPACE

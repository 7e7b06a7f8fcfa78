// SPDX-License-Identifier: MIT
#include "datasets.hpp"

#include <filesystem>
#include <memory>

#ifdef PLARE_HAS_NPZ
#include <plare/npz/cpl_npz.hpp>
#endif

namespace plare_cli {

bool is_dataset_file(const std::string& path) {
  return path.size() > 4 && path.compare(path.size() - 4, 4, ".npz") == 0 &&
         !std::filesystem::is_directory(path);
}

template <plare::Real S>
dataset_input<S> load_dataset_input(const std::string& path) {
  dataset_input<S> in;
  if (!is_dataset_file(path)) {
    in.ds = plare::io::load_dataset<S>(path, &in.info);
    return in;
  }
#ifdef PLARE_HAS_NPZ
  auto data = plare::npz::read_cpl_npz<S>(path);
  in.ds = std::move(data.dataset);
  char digest[16];
  std::snprintf(digest, sizeof digest, "%08x", plare::io::checksum_file(path).crc32c);
  in.info.digest = std::string("npz-") + digest;
  in.info.manifest = {{"format", "cpl-npz"},
                      {"path", path},
                      {"segments", data.segments},
                      {"segment_length", data.segment_length},
                      {"keys", data.keys}};
  auto index = std::make_shared<plare::npz::cpl_npz_index>(
      std::move(static_cast<plare::npz::cpl_npz_index&>(data)));
  const auto resolve = [index, path](const std::string& key) {
    if (!key.empty()) return key;
    if (auto k = plare::npz::default_label_key(*index)) return *k;
    throw plare::usage_error(
        "--labels",
        path +
            " carries no vlm_label or label array; give --labels DIR, or --label-key KEY "
            "(one of its per-segment keys, e.g. rl_sum)");
  };
  in.carried_labels_name = [path, resolve](const std::string& key) {
    return path + ":" + resolve(key);
  };
  const std::string digest_now = in.info.digest;
  in.carried_labels = [index, path, resolve, digest_now](const std::string& key,
                                                         plare::io::artifact_info* info) {
    const std::string k = resolve(key);
    plare::preference_dataset p;
    try {
      p = plare::npz::cpl_preferences(*index, k);
    } catch (const plare::usage_error& e) {
      throw plare::usage_error("--label-key", e.reason());
    }
    if (info) {
      info->manifest = {{"format", "cpl-npz"},
                        {"label_key", k},
                        {"inputs", {{"dataset", {{"path", path}, {"digest", digest_now}}}}}};
      info->digest = digest_now + ":" + k;
    }
    return p;
  };
  return in;
#else
  throw plare::usage_error(
      "--dataset", path + " is an .npz file; this plare was built without plare::npz (libzip-dev)");
#endif
}

template <plare::Real S>
void refuse_unrenderable(const plare::trajectory_dataset<S>& ds, const std::string& path,
                         const std::string& teacher) {
  nlohmann::json g;
  try {
    g = nlohmann::json::parse(ds.generator_json);
  } catch (const nlohmann::json::exception&) {
    return;
  }
  if (!g.is_object() || g.value("renderable", true)) return;
  throw plare::usage_error("--teacher", teacher + " cannot label " + path + ": " +
                                            g.value("not_renderable_because",
                                                    std::string("its states cannot be rendered")));
}

summary describe_dataset_file(const std::string& path) {
#ifdef PLARE_HAS_NPZ
  const auto data = plare::npz::read_cpl_npz<double>(path);
  const auto& ds = data.dataset;
  std::string per;
  nlohmann::json keys = nlohmann::json::object();
  for (const auto& [k, v] : data.per_segment) {
    per += (per.empty() ? "" : ", ") + k + " (" + std::to_string(v.size()) + ")";
    keys[k] = v.size();
  }
  const auto def = plare::npz::default_label_key(data);
  nlohmann::json labels = nullptr;
  if (def) {
    const auto p = plare::npz::cpl_preferences(data, *def);
    const auto c = p.counts();
    labels = {{"key", *def},
              {"pairs", p.size()},
              {"first", c.first},
              {"second", c.second},
              {"equal", c.equal}};
    per += "; labels " + *def + ": " + std::to_string(p.size()) + " pairs (segment i against i + " +
           std::to_string(p.size()) + "; first " + std::to_string(c.first) + ", second " +
           std::to_string(c.second) + ", equal " + std::to_string(c.equal) + ")";
  }
  say(path + ": CPL segment file, " + std::to_string(data.segments) + " segments of " +
      std::to_string(data.segment_length) + " steps, observation " +
      std::to_string(ds.observation_dim()) + ", action " + std::to_string(ds.action_dim()) +
      ", state " + std::to_string(ds.state_dim()) +
      (ds.has_rewards() ? ", rewards" : ", no rewards") +
      "; per-segment keys: " + (per.empty() ? std::string("none") : per) + ", " +
      std::to_string(std::filesystem::file_size(path)) + " bytes");
  return {{"command", "info"},
          {"format", "cpl-npz"},
          {"segments", data.segments},
          {"segment_length", data.segment_length},
          {"episodes", ds.episode_count()},
          {"steps", ds.step_count()},
          {"observation_dim", ds.observation_dim()},
          {"action_dim", ds.action_dim()},
          {"state_dim", ds.state_dim()},
          {"has_rewards", ds.has_rewards()},
          {"keys", data.keys},
          {"per_segment", keys},
          {"labels", labels},
          {"bytes", std::filesystem::file_size(path)}};
#else
  throw plare::usage_error(
      "--dataset", path + " is an .npz file; this plare was built without plare::npz (libzip-dev)");
#endif
}

template dataset_input<float> load_dataset_input<float>(const std::string&);
template dataset_input<double> load_dataset_input<double>(const std::string&);
template void refuse_unrenderable<float>(const plare::trajectory_dataset<float>&,
                                         const std::string&, const std::string&);
template void refuse_unrenderable<double>(const plare::trajectory_dataset<double>&,
                                          const std::string&, const std::string&);

}  // namespace plare_cli

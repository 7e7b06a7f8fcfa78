// SPDX-License-Identifier: MIT
/// @file train/checkpoint.hpp
/// @brief Training checkpoints on disk, and loading a trained policy for evaluation.
///
/// Checkpoint directory (format "plare.checkpoint", version 2), one artifact written through
/// `io::artifact_writer` (staged, fsynced, switched in atomically, files checksummed):
///   manifest.json     "precision" (float32, float64; room for bf16), the step, schedule phase,
///                     RNG and sampler states, the training configuration, "networks" (one
///                     entry per network: kind, dimensions, hidden sizes, parameter count, its
///                     files and optimizer state; today "policy", with room for the baselines'
///                     actor, critics, targets and reward model), "inputs" (digests of the
///                     dataset, the labels and the configuration, compared on resume), caller
///                     metadata ("extra") and the "files" list with sizes and CRC-32C
///   parameters.npy    (P,) the policy's flat parameter vector, layer by layer, each weight
///                     column-major (out x in) then its bias
///   adam_m.npy        (P,) Adam's first moments  ((0,) before the first step after a reset)
///   adam_v.npy        (P,) Adam's second moments
/// Version 1 (the same arrays, the policy's fields at the top level, no file list) is still read.
/// Loading a checkpoint of another shape, precision or version, with a damaged or non-finite
/// array, is a format_error naming the file and the field.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/train/checkpoint.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <filesystem>
#include <string>
#include <vector>

#include "plare/io/durable.hpp"
#include "plare/io/manifest.hpp"
#include "plare/io/npy.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE

inline constexpr const char* checkpoint_format = "plare.checkpoint";
inline constexpr int checkpoint_format_version = 2;

namespace detail {
template <Real S>
constexpr const char* scalar_name() noexcept {
  return std::is_same_v<S, float> ? "float32" : "float64";
}
inline std::string join_sizes(const std::vector<index>& v) {
  std::string s;
  for (index x : v) {
    if (!s.empty()) s += ',';
    s += std::to_string(x);  // appended separately: GCC 12's -Wrestrict misfires on "lit" + string
  }
  return s;
}
}  // namespace detail

/// The training configuration as JSON (stored in checkpoints and `--json` summaries).
inline io::json config_to_json(const train_config& c) {
  return {{"algo", to_string(c.algo)},
          {"hidden", c.hidden},
          {"dropout", c.dropout},
          {"alpha", c.cpl.alpha},
          {"bias", c.cpl.contrastive_bias},
          {"discount", c.cpl.discount},
          {"bc_coeff", c.bc_coeff},
          {"bc_data", c.bc_on == bc_data::all ? "all" : "preferred"},
          {"bc_steps", c.bc_steps},
          {"steps", c.steps},
          {"batch", c.batch},
          {"lr", c.lr},
          {"weight_decay", c.weight_decay},
          {"warmup_steps", c.warmup_steps},
          {"seed", c.seed},
          {"alpha_target", c.alpha_target}};
}

/// The inverse of `config_to_json`; `file` names the manifest for errors.
inline train_config config_from_json(const io::json& j, const std::string& file) {
  train_config c;
  const auto algo = io::get_field<std::string>(j, file, "algo");
  if (algo != "cpl" && algo != "bc") throw data_error(file, "config.algo", "is \"" + algo + "\", expected cpl or bc");
  c.algo = algo == "cpl" ? algorithm::cpl : algorithm::bc;
  c.hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  c.dropout = io::get_field<double>(j, file, "dropout");
  c.cpl.alpha = io::get_field<double>(j, file, "alpha");
  c.cpl.contrastive_bias = io::get_field<double>(j, file, "bias");
  c.cpl.discount = io::get_field<double>(j, file, "discount");
  c.bc_coeff = io::get_field<double>(j, file, "bc_coeff");
  const auto data = io::get_field<std::string>(j, file, "bc_data");
  if (data != "all" && data != "preferred")
    throw data_error(file, "config.bc_data", "is \"" + data + "\", expected all or preferred");
  c.bc_on = data == "all" ? bc_data::all : bc_data::preferred;
  c.bc_steps = io::get_field<index>(j, file, "bc_steps");
  c.steps = io::get_field<index>(j, file, "steps");
  c.batch = io::get_field<index>(j, file, "batch");
  c.lr = io::get_field<double>(j, file, "lr");
  c.weight_decay = io::get_field<double>(j, file, "weight_decay");
  c.warmup_steps = io::get_field<index>(j, file, "warmup_steps");
  c.seed = io::get_field<std::uint64_t>(j, file, "seed");
  // added for --alpha auto (issue 25); absent in older checkpoints: a fixed alpha
  if (j.contains("alpha_target")) c.alpha_target = io::get_field<double>(j, file, "alpha_target");
  return c;
}

/// Writes the complete state of `t` as the checkpoint `dir`, replacing one there atomically.
/// `extra` is stored as the manifest's "extra" object (e.g. the dataset and label paths);
/// `inputs` as its "inputs" (digests of what the run was made from, compared on resume).
template <Real S>
void save_checkpoint(const std::filesystem::path& dir, const trainer<S>& t, const io::json& extra = io::json::object(),
                     const io::json& inputs = io::json::object(), io::file_system& fs = io::default_file_system()) {
  io::artifact_writer w(dir, fs);
  const auto& p = t.policy();
  const auto n = static_cast<std::int64_t>(p.parameter_count());
  auto put = [&](const std::string& name, std::span<const S> v) {
    const std::vector<std::int64_t> shape{static_cast<std::int64_t>(v.size())};
    const std::string header = io::npy_header_bytes(io::detail::dtype_of<S>(), shape, (dir / name).string());
    w.add(name, {std::string_view(header),
                 std::string_view(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(S))});
  };
  put("parameters.npy", p.parameters());
  put("adam_m.npy", t.optimizer().first_moment());
  put("adam_v.npy", t.optimizer().second_moment());
  const trainer_state st = t.state();
  io::json policy = {{"kind", "mlp_gaussian"},
                     {"observation_dim", p.observation_dim()},
                     {"action_dim", p.action_dim()},
                     {"hidden", p.config().hidden},
                     {"dropout", p.config().dropout},
                     {"parameter_count", n},
                     {"parameters", "parameters.npy"},
                     {"optimizer",
                      {{"kind", "adam"},
                       {"step", t.optimizer().step_count()},
                       {"lr", t.optimizer().learning_rate()},
                       {"first_moment", "adam_m.npy"},
                       {"second_moment", "adam_v.npy"}}}};
  io::json j = {{"format", checkpoint_format},
                {"format_version", checkpoint_format_version},
                {"precision", detail::scalar_name<S>()},
                {"networks", {{"policy", policy}}},
                {"step", st.step},
                {"phase", t.phase()},
                {"dropout_rng", st.dropout_rng},
                {"sampler_epoch", st.sampler_epoch},
                {"sampler_cursor", st.sampler_cursor},
                {"segment_length", t.segment_length()},
                {"pair_count", t.pair_count()},
                {"config", config_to_json(t.config())},
                {"inputs", inputs},
                {"extra", extra}};
  w.commit(j);
}

/// Reads a checkpoint's manifest (format and version checked), after recovering an interrupted
/// write (`io::recover_artifact`).
inline io::json read_checkpoint_manifest(const std::filesystem::path& dir) {
  io::recover_artifact(dir);
  return io::read_manifest(dir, checkpoint_format, checkpoint_format_version);
}

/// The training configuration stored in a checkpoint.
inline train_config read_checkpoint_config(const std::filesystem::path& dir) {
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  return config_from_json(io::get_field<io::json>(j, file, "config"), file);
}

namespace detail {
/// The policy network's description in a manifest of either version, and the prefix its fields
/// have in error messages.
struct policy_view {
  io::json j;
  std::string prefix;
  int version = 2;
};
inline policy_view policy_of(const io::json& m, const std::string& file) {
  const int version = m.value("format_version", 1);
  if (version == 1) {
    io::json p = m;
    p["optimizer"] = {{"step", m.value("adam_step", std::int64_t{0})}, {"lr", m.value("adam_lr", 0.0)},
                      {"first_moment", "adam_m.npy"}, {"second_moment", "adam_v.npy"}};
    p["parameters"] = "parameters.npy";
    return {p, "", 1};
  }
  const auto nets = io::get_field<io::json>(m, file, "networks");
  if (!nets.is_object() || !nets.contains("policy"))
    throw data_error(file, "networks", "has no \"policy\" network (networks: " + nets.dump() + ")");
  return {nets["policy"], "networks.policy.", 2};
}
inline std::string precision_of(const io::json& m, const std::string& file) {
  return io::get_field<std::string>(m, file, m.value("format_version", 1) == 1 ? "scalar" : "precision");
}

template <Real S>
void check_checkpoint_shape(const io::json& m, const std::string& file, const mlp_policy<S>& p) {
  const auto scalar = precision_of(m, file);
  if (scalar != scalar_name<S>())
    throw data_error(file, m.value("format_version", 1) == 1 ? "scalar" : "precision",
                       "the checkpoint holds " + scalar + " parameters, this program uses " + scalar_name<S>());
  const auto pv = policy_of(m, file);
  const auto& j = pv.j;
  auto check = [&](const std::string& field, index have, index want) {
    if (have != want)
      throw data_error(file, pv.prefix + field, "is " + std::to_string(have) + ", expected " + std::to_string(want));
  };
  check("observation_dim", io::get_field<index>(j, file, "observation_dim"), p.observation_dim());
  check("action_dim", io::get_field<index>(j, file, "action_dim"), p.action_dim());
  const auto hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  if (hidden != p.config().hidden)
    throw data_error(file, pv.prefix + "hidden", "the checkpoint's hidden sizes are " + join_sizes(hidden) + ", expected " +
                                                       join_sizes(p.config().hidden));
  check("parameter_count", io::get_field<index>(j, file, "parameter_count"), p.parameter_count());
}

/// Reads array `name` (a file listed in the manifest when it has a list), checked finite.
template <Real S>
std::vector<S> read_checkpoint_array(const std::filesystem::path& dir, const io::json& m, const std::string& name,
                                     const std::string& field, std::int64_t n) {
  const std::string mf = (dir / "manifest.json").string();
  const auto files = io::manifest_files(m, mf);
  const io::file_entry* e = nullptr;
  if (files) {
    const auto it = files->find(name);
    if (it == files->end()) throw data_error(mf, "files", "does not list " + name);
    e = &it->second;
  }
  auto a = io::read_npy<S>(dir / name, field, {n}, e).data;
  io::require_finite(a, 0, (dir / name).string(), field);
  return a;
}

template <Real S>
void read_parameters(const std::filesystem::path& dir, const io::json& m, mlp_policy<S>& p) {
  const auto pv = policy_of(m, (dir / "manifest.json").string());
  const auto a = read_checkpoint_array<S>(dir, m, pv.j.value("parameters", "parameters.npy"), "parameters",
                                          p.parameter_count());
  std::copy(a.begin(), a.end(), p.parameters().begin());
}
}  // namespace detail

/// Restores weights, Adam state, step, RNG and sampler states into `t`, which must have been
/// built with the checkpoint's configuration on the same data (see `read_checkpoint_config`).
/// A resumed run then equals an unbroken one bit for bit.
/// @throws data_error naming the file and field on any mismatch.
template <Real S>
void load_checkpoint(const std::filesystem::path& dir, trainer<S>& t) {
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  detail::check_checkpoint_shape(j, file, t.policy());
  const auto seg = io::get_field<index>(j, file, "segment_length");
  if (seg != t.segment_length())
    throw data_error(file, "segment_length", "is " + std::to_string(seg) + ", the training data's is " +
                                                   std::to_string(t.segment_length()));
  const auto pairs = io::get_field<index>(j, file, "pair_count");
  if (pairs != t.pair_count())
    throw data_error(file, "pair_count", "is " + std::to_string(pairs) + ", the training data has " +
                                               std::to_string(t.pair_count()) + " pairs (other labels or filter?)");
  detail::read_parameters(dir, j, t.policy());
  const auto pv = detail::policy_of(j, file);
  const auto opt = io::get_field<io::json>(pv.j, file, "optimizer");
  const auto adam_step = io::get_field<std::int64_t>(opt, file, "step");
  if (adam_step > 0) {
    const std::int64_t n = t.policy().parameter_count();
    auto m = detail::read_checkpoint_array<S>(dir, j, opt.value("first_moment", "adam_m.npy"), "adam_m", n);
    auto v = detail::read_checkpoint_array<S>(dir, j, opt.value("second_moment", "adam_v.npy"), "adam_v", n);
    t.optimizer().restore(adam_step, std::move(m), std::move(v));
  } else {
    // right after a reset the moments are empty ((0,) arrays): nothing to read
    t.optimizer().restore(0, {}, {});
  }
  t.optimizer().set_learning_rate(io::get_field<double>(opt, file, "lr"));
  trainer_state st;
  st.step = io::get_field<index>(j, file, "step");
  st.dropout_rng = io::get_field<rng::state_type>(j, file, "dropout_rng");
  st.sampler_epoch = io::get_field<std::int64_t>(j, file, "sampler_epoch");
  st.sampler_cursor = io::get_field<index>(j, file, "sampler_cursor");
  // the alpha in use when the checkpoint was written (chosen by alpha_target > 0 after BC)
  st.alpha = io::get_field<double>(io::get_field<io::json>(j, file, "config"), file, "alpha");
  t.restore(st);
}

/// Loads the policy of a checkpoint for evaluation or deployment.
template <Real S>
mlp_policy<S> load_policy(const std::filesystem::path& dir) {
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  const auto pv = detail::policy_of(j, file);
  mlp_config c;
  c.observation_dim = io::get_field<index>(pv.j, file, "observation_dim");
  c.action_dim = io::get_field<index>(pv.j, file, "action_dim");
  c.hidden = io::get_field<std::vector<index>>(pv.j, file, "hidden");
  c.dropout = io::get_field<double>(pv.j, file, "dropout");
  try {
    c.validate();
  } catch (const usage_error& e) {
    throw data_error(file, pv.prefix + e.option(), e.reason());
  }
  rng g(0);  // weights are overwritten
  mlp_policy<S> p(c, g);
  detail::check_checkpoint_shape(j, file, p);
  detail::read_parameters(dir, j, p);
  return p;
}

/// Callback: saves a checkpoint into `dir` every `every` updates and at the end of the run.
template <Real S>
struct checkpoint_every {
  checkpoint_every(index every_, std::filesystem::path dir_, io::json extra_ = io::json::object(),
                   io::json inputs_ = io::json::object())
      : every(every_), dir(std::move(dir_)), extra(std::move(extra_)), inputs(std::move(inputs_)) {
    detail::require(every > 0, "checkpoint_every", "must be positive");
  }
  index every;
  std::filesystem::path dir;
  io::json extra;
  io::json inputs;
  index saved = 0;
  void on_step(trainer<S>& t, const step_stats& st) {
    if ((st.step + 1) % every == 0) save(t);
  }
  void on_end(trainer<S>& t) {
    if (saved != t.step()) save(t);
  }

 private:
  void save(trainer<S>& t) {
    save_checkpoint(dir, t, extra, inputs);
    saved = t.step();
  }
};

PLARE_END_NAMESPACE

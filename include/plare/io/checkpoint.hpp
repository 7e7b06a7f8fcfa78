// SPDX-License-Identifier: MIT
/// @file io/checkpoint.hpp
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
#error "plare/io/checkpoint.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "plare/io/durable.hpp"
#include "plare/io/manifest.hpp"
#include "plare/io/npy.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/train/iql.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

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
          {"alpha_target", c.alpha_target},
          {"reward_steps", c.reward_steps},
          {"reward_hidden", c.reward_hidden},
          {"reward_ensemble", c.reward_ensemble},
          {"critic_hidden", c.critic_hidden},
          {"expectile", c.expectile},
          {"beta", c.beta},
          {"iql_discount", c.iql_discount},
          {"polyak", c.polyak},
          {"critic_lr", c.critic_lr},
          {"iql_batch", c.iql_batch},
          {"reward_scale", c.reward_scale},
          {"whole_dataset", c.whole_dataset},
          {"rewards", c.rewards},
          {"precision", to_string(c.precision)}};
}

/// The inverse of `config_to_json`; `file` names the manifest for errors.
inline train_config config_from_json(const io::json& j, const std::string& file) {
  train_config c;
  const auto algo = io::get_field<std::string>(j, file, "algo");
  bool known = false;
  for (algorithm a :
       {algorithm::cpl, algorithm::bc, algorithm::sft, algorithm::iql, algorithm::rlvlmf})
    if (algo == to_string(a)) c.algo = a, known = true;
  if (!known)
    throw data_error(file, "config.algo",
                     "is \"" + algo + "\", expected cpl, bc, sft, iql or rlvlmf");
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
  // added for the baselines (issue 19); absent in older checkpoints: the defaults
  auto opt = [&]<class V>(const char* name, V& into) {
    if (j.contains(name)) into = io::get_field<V>(j, file, name);
  };
  opt("reward_steps", c.reward_steps);
  opt("reward_hidden", c.reward_hidden);
  opt("reward_ensemble", c.reward_ensemble);
  opt("critic_hidden", c.critic_hidden);
  opt("expectile", c.expectile);
  opt("beta", c.beta);
  opt("iql_discount", c.iql_discount);
  opt("polyak", c.polyak);
  opt("critic_lr", c.critic_lr);
  opt("iql_batch", c.iql_batch);
  opt("reward_scale", c.reward_scale);  // added later still; absent: 1
  opt("whole_dataset", c.whole_dataset);
  opt("rewards", c.rewards);
  // added with bf16 training (issue 17); absent: fp32
  if (j.contains("precision")) {
    const auto p = io::get_field<std::string>(j, file, "precision");
    if (p != "fp32" && p != "bf16")
      throw data_error(file, "config.precision", "is \"" + p + "\", expected fp32 or bf16");
    c.precision = p == "bf16" ? compute_precision::bf16 : compute_precision::fp32;
  }
  return c;
}

namespace detail {
/// A network's description in the manifest, its arrays named `<stem>.npy` (and its Adam's
/// `<stem>_adam_m.npy`, `<stem>_adam_v.npy`; the policy keeps version 1's names).
template <Real S>
io::json network_json(const mlp_policy<S>& p, const adam<S>* opt, const std::string& params,
                      const std::string& m, const std::string& v) {
  io::json j = {{"kind", p.config().linear_output ? "mlp_linear" : "mlp_gaussian"},
                {"observation_dim", p.observation_dim()},
                {"action_dim", p.action_dim()},
                {"hidden", p.config().hidden},
                {"dropout", p.config().dropout},
                {"parameter_count", p.parameter_count()},
                {"parameters", params}};
  if (opt)
    j["optimizer"] = {{"kind", "adam"},
                      {"step", opt->step_count()},
                      {"lr", opt->learning_rate()},
                      {"first_moment", m},
                      {"second_moment", v}};
  return j;
}
/// The networks an algorithm owns beside the policy (IQL's critics, the reward model), if any.
template <class T>
auto owned_networks_of(const T& t) {
  if constexpr (requires { t.algorithm().networks(); })
    return t.algorithm().networks();
  else
    return std::vector<owned_network<typename T::scalar_type>>{};
}
}  // namespace detail

/// Writes the complete state of `t` as the checkpoint `dir`, replacing one there atomically:
/// the policy and its Adam, and every network the algorithm owns (`networks()`: IQL's V, Q and
/// target networks, the reward model) with its Adam, all under "networks" in one manifest.
/// `extra` is stored as the manifest's "extra" object (e.g. the dataset and label paths);
/// `inputs` as its "inputs" (digests of what the run was made from, compared on resume).
/// `T`: a `basic_trainer` with an `mlp_policy<S>` and `adam<S>` (`trainer<S>`, `iql_trainer<S>`).
template <class T>
void save_checkpoint(const std::filesystem::path& dir, const T& t,
                     const io::json& extra = io::json::object(),
                     const io::json& inputs = io::json::object(),
                     io::file_system& fs = io::default_file_system()) {
  using S = typename T::scalar_type;
  io::artifact_writer w(dir, fs);
  const auto& p = t.policy();
  auto put = [&](const std::string& name, std::span<const S> v) {
    const std::vector<std::int64_t> shape{static_cast<std::int64_t>(v.size())};
    const std::string header =
        io::npy_header_bytes(io::detail::dtype_of<S>(), shape, (dir / name).string());
    w.add(name, {std::string_view(header),
                 std::string_view(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(S))});
  };
  put("parameters.npy", p.parameters());
  put("adam_m.npy", t.optimizer().first_moment());
  put("adam_v.npy", t.optimizer().second_moment());
  const trainer_state st = t.state();
  io::json nets = {{"policy", detail::network_json(p, &t.optimizer(), "parameters.npy",
                                                   "adam_m.npy", "adam_v.npy")}};
  for (const auto& n : detail::owned_networks_of(t)) {
    const std::string stem = n.name;
    put(stem + ".npy", std::as_const(*n.net).parameters());
    if (n.opt) {
      put(stem + "_adam_m.npy", n.opt->first_moment());
      put(stem + "_adam_v.npy", n.opt->second_moment());
    }
    nets[n.name] = detail::network_json(*n.net, n.opt, stem + ".npy", stem + "_adam_m.npy",
                                        stem + "_adam_v.npy");
  }
  io::json j = {{"format", checkpoint_format},
                {"format_version", checkpoint_format_version},
                {"precision", detail::scalar_name<S>()},
                {"networks", nets},
                {"step", st.step},
                {"phase", t.phase()},
                {"dropout_rng", st.dropout_rng},
                {"sampler_epoch", st.sampler_epoch},
                {"sampler_cursor", st.sampler_cursor},
                {"extra_sampler_epoch", st.extra_epoch},
                {"extra_sampler_cursor", st.extra_cursor},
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
    p["optimizer"] = {{"step", io::field_or(m, file, "adam_step", std::int64_t{0})},
                      {"lr", io::field_or(m, file, "adam_lr", 0.0)},
                      {"first_moment", "adam_m.npy"},
                      {"second_moment", "adam_v.npy"}};
    p["parameters"] = "parameters.npy";
    return {p, "", 1};
  }
  const auto nets = io::get_field<io::json>(m, file, "networks");
  if (!nets.is_object() || !nets.contains("policy"))
    throw data_error(file, "networks", "has no \"policy\" network (networks: " + nets.dump() + ")");
  return {nets["policy"], "networks.policy.", 2};
}
inline std::string precision_of(const io::json& m, const std::string& file) {
  return io::get_field<std::string>(m, file,
                                    m.value("format_version", 1) == 1 ? "scalar" : "precision");
}

template <Real S>
void check_network_shape(const io::json& j, const std::string& file, const std::string& prefix,
                         const mlp_policy<S>& p) {
  auto check = [&](const std::string& field, index have, index want) {
    if (have != want)
      throw data_error(file, prefix + field,
                       "is " + std::to_string(have) + ", expected " + std::to_string(want));
  };
  check("observation_dim", io::get_field<index>(j, file, "observation_dim"), p.observation_dim());
  check("action_dim", io::get_field<index>(j, file, "action_dim"), p.action_dim());
  const auto hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  if (hidden != p.config().hidden)
    throw data_error(file, prefix + "hidden",
                     "the checkpoint's hidden sizes are " + join_sizes(hidden) + ", expected " +
                         join_sizes(p.config().hidden));
  check("parameter_count", io::get_field<index>(j, file, "parameter_count"), p.parameter_count());
}

template <Real S>
void check_checkpoint_shape(const io::json& m, const std::string& file, const mlp_policy<S>& p) {
  const auto scalar = precision_of(m, file);
  if (scalar != scalar_name<S>())
    throw data_error(
        file, m.value("format_version", 1) == 1 ? "scalar" : "precision",
        "the checkpoint holds " + scalar + " parameters, this program uses " + scalar_name<S>());
  const auto pv = policy_of(m, file);
  const auto& j = pv.j;
  auto check = [&](const std::string& field, index have, index want) {
    if (have != want)
      throw data_error(file, pv.prefix + field,
                       "is " + std::to_string(have) + ", expected " + std::to_string(want));
  };
  check("observation_dim", io::get_field<index>(j, file, "observation_dim"), p.observation_dim());
  check("action_dim", io::get_field<index>(j, file, "action_dim"), p.action_dim());
  const auto hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  if (hidden != p.config().hidden)
    throw data_error(file, pv.prefix + "hidden",
                     "the checkpoint's hidden sizes are " + join_sizes(hidden) + ", expected " +
                         join_sizes(p.config().hidden));
  check("parameter_count", io::get_field<index>(j, file, "parameter_count"), p.parameter_count());
}

/// Reads array `name` (a file listed in the manifest when it has a list), checked finite.
template <Real S>
std::vector<S> read_checkpoint_array(const std::filesystem::path& dir, const io::json& m,
                                     const std::string& name, const std::string& field,
                                     std::int64_t n) {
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

/// `j[field]` as a string, `fallback` when absent; another type is a data_error naming the
/// field (nlohmann's `value()` would throw its own type_error).
inline std::string string_field(const io::json& j, const std::string& file,
                                const std::string& prefix, const char* field,
                                const char* fallback) {
  if (!j.is_object() || !j.contains(field)) return fallback;
  if (!j[field].is_string())
    throw data_error(file, prefix + field, "is not a string (value " + j[field].dump() + ")");
  return j[field].get<std::string>();
}

/// The parameter count of an MLP of `c`'s sizes, computed without overflow.
/// @throws data_error naming the hidden sizes when it would exceed 2^40 (no file holds more).
inline index checked_parameter_count(const mlp_config& c, const std::string& file,
                                     const std::string& prefix) {
  std::vector<index> sizes{c.observation_dim};
  sizes.insert(sizes.end(), c.hidden.begin(), c.hidden.end());
  sizes.push_back(c.action_dim);
  constexpr index limit = index{1} << 40;
  index n = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    index layer = 0;
    if (__builtin_mul_overflow(sizes[l] + 1, sizes[l + 1], &layer) ||
        __builtin_add_overflow(n, layer, &n) || n > limit)
      throw data_error(file, prefix + "hidden",
                       "the layer sizes (" + std::to_string(c.observation_dim) + ", " +
                           join_sizes(c.hidden) + ", " + std::to_string(c.action_dim) +
                           ") need more than 2^40 parameters");
  }
  return n;
}

template <Real S>
void read_parameters(const std::filesystem::path& dir, const io::json& m, mlp_policy<S>& p) {
  const auto pv = policy_of(m, (dir / "manifest.json").string());
  const auto a = read_checkpoint_array<S>(dir, m,
                                          string_field(pv.j, (dir / "manifest.json").string(),
                                                       pv.prefix, "parameters", "parameters.npy"),
                                          "parameters", p.parameter_count());
  std::copy(a.begin(), a.end(), p.parameters().begin());
}
}  // namespace detail

/// Restores weights, Adam state, step, RNG and sampler states into `t`, which must have been
/// built with the checkpoint's configuration on the same data (see `read_checkpoint_config`).
/// A resumed run then equals an unbroken one bit for bit.
/// @throws data_error naming the file and field on any mismatch.
template <class T>
void load_checkpoint(const std::filesystem::path& dir, T& t) {
  using S = typename T::scalar_type;
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  detail::check_checkpoint_shape(j, file, t.policy());
  const auto seg = io::get_field<index>(j, file, "segment_length");
  if (seg != t.segment_length())
    throw data_error(file, "segment_length",
                     "is " + std::to_string(seg) + ", the training data's is " +
                         std::to_string(t.segment_length()));
  const auto pairs = io::get_field<index>(j, file, "pair_count");
  if (pairs != t.pair_count())
    throw data_error(file, "pair_count",
                     "is " + std::to_string(pairs) + ", the training data has " +
                         std::to_string(t.pair_count()) + " pairs (other labels or filter?)");
  detail::read_parameters(dir, j, t.policy());
  const auto pv = detail::policy_of(j, file);
  const auto opt = io::get_field<io::json>(pv.j, file, "optimizer");
  const auto adam_step = io::get_field<std::int64_t>(opt, file, "step");
  if (adam_step > 0) {
    const std::int64_t n = t.policy().parameter_count();
    auto m = detail::read_checkpoint_array<S>(
        dir, j,
        detail::string_field(opt, file, pv.prefix + "optimizer.", "first_moment", "adam_m.npy"),
        "adam_m", n);
    auto v = detail::read_checkpoint_array<S>(
        dir, j,
        detail::string_field(opt, file, pv.prefix + "optimizer.", "second_moment", "adam_v.npy"),
        "adam_v", n);
    t.optimizer().restore(adam_step, std::move(m), std::move(v));
  } else {
    // right after a reset the moments are empty ((0,) arrays): nothing to read
    t.optimizer().restore(0, {}, {});
  }
  t.optimizer().set_learning_rate(io::get_field<double>(opt, file, "lr"));
  // the algorithm's own networks (issue 19), each with its Adam
  for (const auto& n : detail::owned_networks_of(t)) {
    const auto nets = io::get_field<io::json>(j, file, "networks");
    if (!nets.contains(n.name))
      throw data_error(
          file, "networks",
          "has no \"" + n.name + "\" network, which this algorithm needs (networks: " +
              [&] {
                std::string k;
                for (const auto& [name, v] : nets.items()) k += (k.empty() ? "" : ", ") + name;
                return k;
              }() +
              ")");
    const io::json& nj = nets[n.name];
    const std::string prefix = "networks." + n.name + ".";
    detail::check_network_shape(nj, file, prefix, *n.net);
    const auto params =
        detail::read_checkpoint_array<S>(dir, j, io::get_field<std::string>(nj, file, "parameters"),
                                         prefix + "parameters", n.net->parameter_count());
    std::copy(params.begin(), params.end(), n.net->parameters().begin());
    if (n.opt) {
      const auto o = io::get_field<io::json>(nj, file, "optimizer");
      const auto k = io::get_field<std::int64_t>(o, file, "step");
      if (k > 0) {
        const std::int64_t np = n.net->parameter_count();
        auto m1 = detail::read_checkpoint_array<S>(
            dir, j, io::get_field<std::string>(o, file, "first_moment"), prefix + "adam_m", np);
        auto m2 = detail::read_checkpoint_array<S>(
            dir, j, io::get_field<std::string>(o, file, "second_moment"), prefix + "adam_v", np);
        n.opt->restore(k, std::move(m1), std::move(m2));
      } else {
        n.opt->restore(0, {}, {});
      }
      n.opt->set_learning_rate(io::get_field<double>(o, file, "lr"));
    }
  }
  trainer_state st;
  st.step = io::get_field<index>(j, file, "step");
  st.dropout_rng = io::get_field<rng::state_type>(j, file, "dropout_rng");
  st.sampler_epoch = io::get_field<std::int64_t>(j, file, "sampler_epoch");
  st.sampler_cursor = io::get_field<index>(j, file, "sampler_cursor");
  if (j.contains("extra_sampler_epoch")) {  // issue 19: IQL's transition sampler
    st.extra_epoch = io::get_field<std::int64_t>(j, file, "extra_sampler_epoch");
    st.extra_cursor = io::get_field<index>(j, file, "extra_sampler_cursor");
  }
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
  // the sizes come from the file: their parameter count is computed without overflow and the
  // parameters are read (their file must hold that many) before a policy of those sizes is
  // allocated, so a manifest saying hidden = [10^9, 10^9] is an error, not 8 EB of memory
  const index n = detail::checked_parameter_count(c, file, pv.prefix);
  const auto stated = io::get_field<index>(pv.j, file, "parameter_count");
  if (stated != n)
    throw data_error(file, pv.prefix + "parameter_count",
                     "is " + std::to_string(stated) + ", the layer sizes (" +
                         std::to_string(c.observation_dim) + ", " + detail::join_sizes(c.hidden) +
                         ", " + std::to_string(c.action_dim) + ") have " + std::to_string(n));
  const auto params = detail::read_checkpoint_array<S>(
      dir, j, detail::string_field(pv.j, file, pv.prefix, "parameters", "parameters.npy"),
      "parameters", n);
  rng g(0);  // weights are overwritten
  mlp_policy<S> p(c, g);
  detail::check_checkpoint_shape(j, file, p);
  std::copy(params.begin(), params.end(), p.parameters().begin());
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
  /// Whether the update of step `step` is followed by a checkpoint.
  bool saves_after(index step) const noexcept { return (step + 1) % every == 0; }
  template <class T>
  void on_step(T& t, const step_stats& st) {
    if (saves_after(st.step)) save(t);
  }
  template <class T>
  void on_end(T& t) {
    if (saved != t.step()) save(t);
  }

 private:
  template <class T>
  void save(T& t) {
    save_checkpoint(dir, t, extra, inputs);
    saved = t.step();
  }
};

}  // namespace io
PLARE_END_NAMESPACE

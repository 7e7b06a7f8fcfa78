// SPDX-License-Identifier: MIT
/// @file train/checkpoint.hpp
/// @brief Training checkpoints on disk, and loading a trained policy for evaluation.
///
/// Checkpoint directory (format "plare.checkpoint", version 1):
///   manifest.json     scalar type, dimensions, hidden sizes, parameter count, step, schedule
///                     phase, Adam step count and learning rate, RNG and sampler states, the
///                     full training configuration, and caller metadata ("extra": data paths)
///   parameters.npy    (P,) float32 or float64: the policy's flat parameter vector, layer by
///                     layer, each weight column-major (out x in) then its bias
///   adam_m.npy        (P,) Adam's first moments  ((0,) before the first step after a reset)
///   adam_v.npy        (P,) Adam's second moments
/// Arrays are written first and the manifest last, each atomically, into `<dir>.tmp`, which then
/// replaces `<dir>`: a directory with a manifest is a complete checkpoint. Loading a checkpoint
/// of another shape, scalar type or version is a format_error naming the file and the field.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/train/checkpoint.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <filesystem>
#include <string>
#include <vector>

#include "plare/io/manifest.hpp"
#include "plare/io/npy.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/train/trainer.hpp"

PLARE_BEGIN_NAMESPACE

inline constexpr const char* checkpoint_format = "plare.checkpoint";
inline constexpr int checkpoint_format_version = 1;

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
  if (algo != "cpl" && algo != "bc") throw format_error(file, "config.algo", "is \"" + algo + "\", expected cpl or bc");
  c.algo = algo == "cpl" ? algorithm::cpl : algorithm::bc;
  c.hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  c.dropout = io::get_field<double>(j, file, "dropout");
  c.cpl.alpha = io::get_field<double>(j, file, "alpha");
  c.cpl.contrastive_bias = io::get_field<double>(j, file, "bias");
  c.cpl.discount = io::get_field<double>(j, file, "discount");
  c.bc_coeff = io::get_field<double>(j, file, "bc_coeff");
  const auto data = io::get_field<std::string>(j, file, "bc_data");
  if (data != "all" && data != "preferred")
    throw format_error(file, "config.bc_data", "is \"" + data + "\", expected all or preferred");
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

/// Writes the complete state of `t` into `dir` (replacing an existing checkpoint there).
/// `extra` is stored as the manifest's "extra" object (e.g. the dataset and label paths).
template <Real S>
void save_checkpoint(const std::filesystem::path& dir, const trainer<S>& t, const io::json& extra = io::json::object()) {
  namespace fs = std::filesystem;
  fs::path tmp = dir;
  tmp += ".tmp";
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  const auto& p = t.policy();
  const auto n = static_cast<std::int64_t>(p.parameter_count());
  io::write_npy(tmp / "parameters.npy", std::span<const S>(p.parameters()), {n});
  const auto& m = t.optimizer().first_moment();
  const auto& v = t.optimizer().second_moment();
  io::write_npy(tmp / "adam_m.npy", std::span<const S>(m), {static_cast<std::int64_t>(m.size())});
  io::write_npy(tmp / "adam_v.npy", std::span<const S>(v), {static_cast<std::int64_t>(v.size())});
  const trainer_state st = t.state();
  io::json j = {{"format", checkpoint_format},
                {"format_version", checkpoint_format_version},
                {"scalar", detail::scalar_name<S>()},
                {"observation_dim", p.observation_dim()},
                {"action_dim", p.action_dim()},
                {"hidden", p.config().hidden},
                {"dropout", p.config().dropout},
                {"parameter_count", n},
                {"step", st.step},
                {"phase", t.phase()},
                {"adam_step", t.optimizer().step_count()},
                {"adam_lr", t.optimizer().learning_rate()},
                {"dropout_rng", st.dropout_rng},
                {"sampler_epoch", st.sampler_epoch},
                {"sampler_cursor", st.sampler_cursor},
                {"segment_length", t.segment_length()},
                {"pair_count", t.pair_count()},
                {"config", config_to_json(t.config())},
                {"extra", extra}};
  io::write_manifest(tmp, j);
  fs::remove_all(dir);
  fs::rename(tmp, dir);
}

/// Reads a checkpoint's manifest (format and version checked).
inline io::json read_checkpoint_manifest(const std::filesystem::path& dir) {
  return io::read_manifest(dir, checkpoint_format, checkpoint_format_version);
}

/// The training configuration stored in a checkpoint.
inline train_config read_checkpoint_config(const std::filesystem::path& dir) {
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  return config_from_json(io::get_field<io::json>(j, file, "config"), file);
}

namespace detail {
template <Real S>
void check_checkpoint_shape(const io::json& j, const std::string& file, const mlp_policy<S>& p) {
  const auto scalar = io::get_field<std::string>(j, file, "scalar");
  if (scalar != scalar_name<S>())
    throw format_error(file, "scalar", "the checkpoint holds " + scalar + " parameters, this program uses " +
                                           scalar_name<S>());
  auto check = [&](const char* field, index have, index want) {
    if (have != want)
      throw format_error(file, field, "is " + std::to_string(have) + ", expected " + std::to_string(want));
  };
  check("observation_dim", io::get_field<index>(j, file, "observation_dim"), p.observation_dim());
  check("action_dim", io::get_field<index>(j, file, "action_dim"), p.action_dim());
  const auto hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  if (hidden != p.config().hidden)
    throw format_error(file, "hidden", "the checkpoint's hidden sizes are " + join_sizes(hidden) + ", expected " +
                                           join_sizes(p.config().hidden));
  check("parameter_count", io::get_field<index>(j, file, "parameter_count"), p.parameter_count());
}
template <Real S>
void read_parameters(const std::filesystem::path& dir, mlp_policy<S>& p) {
  const auto a = io::read_npy<S>(dir / "parameters.npy", "parameters", {p.parameter_count()});
  std::copy(a.data.begin(), a.data.end(), p.parameters().begin());
}
}  // namespace detail

/// Restores weights, Adam state, step, RNG and sampler states into `t`, which must have been
/// built with the checkpoint's configuration on the same data (see `read_checkpoint_config`).
/// A resumed run then equals an unbroken one bit for bit.
/// @throws format_error naming the file and field on any mismatch.
template <Real S>
void load_checkpoint(const std::filesystem::path& dir, trainer<S>& t) {
  const io::json j = read_checkpoint_manifest(dir);
  const std::string file = (dir / "manifest.json").string();
  detail::check_checkpoint_shape(j, file, t.policy());
  const auto seg = io::get_field<index>(j, file, "segment_length");
  if (seg != t.segment_length())
    throw format_error(file, "segment_length", "is " + std::to_string(seg) + ", the training data's is " +
                                                   std::to_string(t.segment_length()));
  const auto pairs = io::get_field<index>(j, file, "pair_count");
  if (pairs != t.pair_count())
    throw format_error(file, "pair_count", "is " + std::to_string(pairs) + ", the training data has " +
                                               std::to_string(t.pair_count()) + " pairs (other labels or filter?)");
  detail::read_parameters(dir, t.policy());
  const auto adam_step = io::get_field<std::int64_t>(j, file, "adam_step");
  if (adam_step > 0) {
    const std::int64_t n = t.policy().parameter_count();
    auto m = io::read_npy<S>(dir / "adam_m.npy", "adam_m", {n});
    auto v = io::read_npy<S>(dir / "adam_v.npy", "adam_v", {n});
    t.optimizer().restore(adam_step, std::move(m.data), std::move(v.data));
  } else {
    // right after a reset the moments are empty ((0,) arrays): nothing to read
    t.optimizer().restore(0, {}, {});
  }
  t.optimizer().set_learning_rate(io::get_field<double>(j, file, "adam_lr"));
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
  mlp_config c;
  c.observation_dim = io::get_field<index>(j, file, "observation_dim");
  c.action_dim = io::get_field<index>(j, file, "action_dim");
  c.hidden = io::get_field<std::vector<index>>(j, file, "hidden");
  c.dropout = io::get_field<double>(j, file, "dropout");
  try {
    c.validate();
  } catch (const config_error& e) {
    throw format_error(file, e.option(), e.what());
  }
  rng g(0);  // weights are overwritten
  mlp_policy<S> p(c, g);
  detail::check_checkpoint_shape(j, file, p);
  detail::read_parameters(dir, p);
  return p;
}

/// Callback: saves a checkpoint into `dir` every `every` updates and at the end of the run.
template <Real S>
struct checkpoint_every {
  checkpoint_every(index every_, std::filesystem::path dir_, io::json extra_ = io::json::object())
      : every(every_), dir(std::move(dir_)), extra(std::move(extra_)) {
    detail::require(every > 0, "checkpoint_every", "must be positive");
  }
  index every;
  std::filesystem::path dir;
  io::json extra;
  index saved = 0;
  void on_step(trainer<S>& t, const step_stats& st) {
    if ((st.step + 1) % every == 0) save(t);
  }
  void on_end(trainer<S>& t) {
    if (saved != t.step()) save(t);
  }

 private:
  void save(trainer<S>& t) {
    save_checkpoint(dir, t, extra);
    saved = t.step();
  }
};

PLARE_END_NAMESPACE

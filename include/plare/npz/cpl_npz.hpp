// SPDX-License-Identifier: MIT
/// @file npz/cpl_npz.hpp
/// @brief CPL's and PLARE's segment files (algorithm.md C.3, D): read one into a plare dataset
///        (each stored segment one episode) with its labels, and write a plare dataset with its
///        labels as one that their Python loaders read unchanged.
///
/// The layout: `obs` (N, L, D), `action` (N, L, A), `reward` (N, L), optional `state`
/// (N, L, S) and `timestep` (N, L), per-segment keys (N,) (`rl_sum`, `rl_dir`, ..., `done`,
/// `discount`), and PLARE's `vlm_label` (K,). Nested keys are flattened with CPL's `.` separator
/// (`obs.image`); an observation stored only as nested keys (`obs.a`, `obs.b`) is their
/// concatenation in key order. There are no pair indices: the comparison layout pairs segment i
/// with segment i + K for i in [0, K), K ("capacity") the number of labels, exactly as
/// `plare label --layout cpl` pairs its 2N segments.
///
/// A label key is read by its length: K <= N / 2 values in {0, 1, -1} (PLARE's `vlm_label`,
/// 1 = segment i + K better, -1 = equal; 0.5 is read as equal too) label the pairs directly; N
/// values are per-segment scores (CPL's `label_key: rl_sum`), and pair i of K = N / 2 prefers
/// the segment with the higher score, equal scores being equal.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "plare/core/dataset.hpp"
#include "plare/core/preference.hpp"
#include "plare/npz/npz.hpp"
#include "plare/io/durable.hpp"

PLARE_BEGIN_NAMESPACE
namespace npz {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Member names of the layout (CPL's defaults).
struct cpl_npz_keys {
  std::string observations = "obs";
  std::string actions = "action";
  std::string rewards = "reward";
  std::string states = "state";
  std::string timestep = "timestep";
};

/// Why a VLM teacher cannot label a CPL file: its `state` arrays are MetaWorld's simulator
/// states (qpos, qvel, mocap, rand_vec of MetaWorld's own XML), which plare's MJCF models of the
/// tasks cannot replay, and the file names no task to render.
inline constexpr const char* cpl_npz_not_renderable =
    "its 'state' arrays are MetaWorld simulator states (MetaWorld's own models, mujoco-py), which "
    "plare's "
    "MJCF task models cannot replay or render; use an oracle or noisy teacher, or the file's own "
    "labels";

/// What a CPL segment file holds beside its arrays: enough to make its pairs and labels.
struct cpl_npz_index {
  std::string file;
  /// Every member of the archive.
  std::vector<std::string> keys;
  /// Every 1-D member of N or fewer values (scores, labels, done, discount), as double.
  std::map<std::string, std::vector<double>> per_segment;
  index segments = 0;        ///< N
  index segment_length = 0;  ///< L
  /// Whether `state` was stored (then the dataset's states are CPL's, not plare's).
  bool has_states = false;
};

/// A CPL segment file read into plare's types.
template <Real Scalar>
struct cpl_npz_data : cpl_npz_index {
  /// One episode per stored segment, all of `segment_length` steps; `timestep` (when stored) is
  /// the extra array "timestep". The file has no success flags: every step's is 0.
  trajectory_dataset<Scalar> dataset;
};

namespace detail {
inline std::string key_list(const std::vector<std::string>& keys) {
  std::string s;
  for (const auto& k : keys) s += (s.empty() ? "" : ", ") + k;
  return s;
}

/// An (N, L, rest...) member, its trailing dimensions flattened into one (N, L, D).
template <class T>
io::npy_array<T> read_segments(const npz_reader& z, const std::string& key, std::int64_t n,
                               std::int64_t l, bool per_step_vector) {
  auto a = z.read<T>(key);
  const std::string member = key + ".npy";
  const std::size_t min_rank = per_step_vector ? 3 : 2;
  if (a.shape.size() < min_rank || (!per_step_vector && a.shape.size() != 2))
    throw data_error(z.file(), member,
                     "has shape " + io::detail::shape_string(a.shape) + ", expected " +
                         (per_step_vector ? "(segments, steps, dim)" : "(segments, steps)"));
  if ((n >= 0 && a.shape[0] != n) || (l >= 0 && a.shape[1] != l))
    throw data_error(z.file(), member,
                     "has shape " + io::detail::shape_string(a.shape) + ", the observations are (" +
                         std::to_string(n) + ", " + std::to_string(l) + ", ...)");
  if (per_step_vector) {
    std::int64_t d = 1;
    for (std::size_t i = 2; i < a.shape.size(); ++i) d *= a.shape[i];
    a.shape = {a.shape[0], a.shape[1], d};
  }
  return a;
}

template <class T>
void require_finite_member(const std::vector<T>& v, const std::string& file,
                           const std::string& member) {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) [[unlikely]]
      throw data_error(file, member,
                       "non-finite value " + std::to_string(v[i]) + " at flat index " +
                           std::to_string(i) + " (plare trains only on finite numbers)");
}
}  // namespace detail

/// Reads the CPL segment file `file`. @throws data_error naming the archive and the member
/// (missing member, wrong rank, shape or dtype, a truncated or damaged member, non-finite values).
template <Real Scalar>
cpl_npz_data<Scalar> read_cpl_npz(const std::filesystem::path& file,
                                  const cpl_npz_keys& keys = {}) {
  const npz_reader z(file);
  cpl_npz_data<Scalar> out;
  out.file = z.file();
  out.keys = z.keys();
  // observations: the key itself, or the concatenation of its nested keys
  std::vector<std::string> obs_parts;
  if (z.contains(keys.observations)) {
    obs_parts.push_back(keys.observations);
  } else {
    for (const auto& k : z.keys())
      if (k.rfind(keys.observations + ".", 0) == 0) obs_parts.push_back(k);
    if (obs_parts.empty())
      throw data_error(z.file(), keys.observations + ".npy",
                       "missing: a CPL segment file has '" + keys.observations +
                           "' (segments, steps, dim); the archive holds " + z.list_keys());
  }
  std::int64_t n = -1, l = -1, d = 0;
  std::vector<io::npy_array<Scalar>> parts;
  for (const auto& k : obs_parts) {
    parts.push_back(detail::read_segments<Scalar>(z, k, n, l, true));
    n = parts.back().shape[0];
    l = parts.back().shape[1];
    d += parts.back().shape[2];
    detail::require_finite_member(parts.back().data, z.file(), k + ".npy");
  }
  if (n <= 0 || l <= 0 || d <= 0)
    throw data_error(z.file(), obs_parts.front() + ".npy",
                     "holds no segments (shape " + io::detail::shape_string({n, l, d}) + ")");
  if (!z.contains(keys.actions))
    throw data_error(z.file(), keys.actions + ".npy",
                     "missing: a CPL segment file has '" + keys.actions +
                         "' (segments, steps, action_dim); the archive holds " + z.list_keys());
  auto act = detail::read_segments<Scalar>(z, keys.actions, n, l, true);
  detail::require_finite_member(act.data, z.file(), keys.actions + ".npy");
  const std::int64_t a_dim = act.shape[2];
  std::optional<io::npy_array<Scalar>> rew;
  if (z.contains(keys.rewards)) {
    rew = detail::read_segments<Scalar>(z, keys.rewards, n, l, false);
    detail::require_finite_member(rew->data, z.file(), keys.rewards + ".npy");
  }
  std::optional<io::npy_array<double>> st;
  if (z.contains(keys.states)) {
    st = detail::read_segments<double>(z, keys.states, n, l, true);
    detail::require_finite_member(st->data, z.file(), keys.states + ".npy");
    out.has_states = true;
  }
  std::optional<io::npy_array<Scalar>> ts;
  if (z.contains(keys.timestep)) ts = detail::read_segments<Scalar>(z, keys.timestep, n, l, false);

  const std::int64_t s_dim = st ? st->shape[2] : 0;
  out.segment_length = l;
  out.segments = n;
  out.dataset = trajectory_dataset<Scalar>(d, a_dim, s_dim, rew.has_value());
  auto raw = out.dataset.raw();
  const auto steps = static_cast<std::size_t>(n * l);
  // (N, L, D) C order is plare's D x (N L) column-major storage: step t of segment i is column i L
  // + t
  if (parts.size() == 1) {
    *raw.observations = std::move(parts.front().data);
    parts.clear();
  } else {
    raw.observations->resize(steps * static_cast<std::size_t>(d));
  }
  std::int64_t col0 = 0;
  for (const auto& p : parts) {
    const std::int64_t pd = p.shape[2];
    for (std::size_t s = 0; s < steps; ++s)
      std::copy_n(p.data.data() + s * static_cast<std::size_t>(pd), pd,
                  raw.observations->data() + s * static_cast<std::size_t>(d) + col0);
    col0 += pd;
  }
  *raw.actions = std::move(act.data);
  if (rew) *raw.rewards = std::move(rew->data);
  if (st) *raw.states = std::move(st->data);
  raw.step_success->assign(steps, 0);
  raw.episode_success->assign(static_cast<std::size_t>(n), 0);
  raw.offsets->resize(static_cast<std::size_t>(n) + 1);
  for (std::int64_t i = 0; i <= n; ++i) (*raw.offsets)[static_cast<std::size_t>(i)] = i * l;
  if (ts)
    out.dataset.extras()["timestep"] = Eigen::Map<const matrix<Scalar>>(ts->data.data(), 1, n * l);

  // the 1-D members: scores, labels, done, discount
  for (const auto& k : z.keys()) {
    if (k == keys.observations || k == keys.actions || k == keys.rewards || k == keys.states ||
        k == keys.timestep)
      continue;
    const io::npy_header h = z.header(k);
    if (h.shape.size() != 1 || h.shape[0] > n) continue;
    const bool floating = h.type == io::dtype::f4 || h.type == io::dtype::f8;
    if (floating)
      out.per_segment[k] = z.read<double>(k).data;
    else {
      const auto v = z.read<std::int64_t>(k).data;
      out.per_segment[k].assign(v.begin(), v.end());
    }
  }
  out.dataset.generator_json = nlohmann::json{
      {"imported_from",
       {{"format", "cpl-npz"}, {"path", out.file}, {"segments", n}, {"segment_length", l}}},
      {"renderable", false},
      {"not_renderable_because",
       cpl_npz_not_renderable}}.dump();
  return out;
}

/// The label keys of `data` in the order `plare` picks a default: `vlm_label`, then `label`.
inline std::optional<std::string> default_label_key(const cpl_npz_index& data) {
  for (const char* k : {"vlm_label", "label"})
    if (data.per_segment.count(k)) return std::string(k);
  return std::nullopt;
}

/// The pairs of the comparison layout and their labels from `label_key` (see the file comment).
/// @throws usage_error (option `label_key`) for a key that is not there; data_error naming the
///         member and the entry for a value that is not a label, or a length that fits neither
///         rule.
inline preference_dataset cpl_preferences(const cpl_npz_index& data, const std::string& label_key) {
  const auto it = data.per_segment.find(label_key);
  if (it == data.per_segment.end()) {
    std::vector<std::string> names;
    for (const auto& [k, v] : data.per_segment) names.push_back(k);
    const bool exists = std::find(data.keys.begin(), data.keys.end(), label_key) != data.keys.end();
    throw usage_error(
        "label_key",
        "'" + label_key + "' " +
            (exists ? "is not a 1-D array of at most one value per segment" : "is not a member") +
            " of " + data.file + " (its per-segment keys: " +
            (names.empty() ? std::string("none") : detail::key_list(names)) + ")");
  }
  const auto& v = it->second;
  const index n = data.segments, l = data.segment_length;
  const std::string member = label_key + ".npy";
  const auto size = static_cast<index>(v.size());
  preference_dataset p;
  p.source_dataset = data.file;
  auto add = [&](index i, index cap, preference y) {
    preference_record r;
    r.pair = {{i, 0, l}, {i + cap, 0, l}};
    r.value = label{y};
    r.teacher = "file:" + label_key;
    p.records.push_back(std::move(r));
  };
  if (size == n) {  // per-segment scores: CPL's comparison mode
    const index cap = n / 2;
    if (cap == 0) throw data_error(data.file, member, "one segment is no pair");
    for (index i = 0; i < cap; ++i) {
      const double a = v[static_cast<std::size_t>(i)], b = v[static_cast<std::size_t>(i + cap)];
      if (!std::isfinite(a) || !std::isfinite(b))
        throw data_error(
            data.file, member,
            "score " + std::to_string(std::isfinite(a) ? i + cap : i) + " is not finite");
      add(i, cap, a < b ? preference::second : (a > b ? preference::first : preference::equal));
    }
    p.settings_json =
        nlohmann::json{{"label_key", label_key}, {"kind", "scores"}, {"capacity", cap}}.dump();
  } else if (size >= 1 && 2 * size <= n) {  // PLARE's vlm_label: one label per pair
    for (index i = 0; i < size; ++i) {
      const double x = v[static_cast<std::size_t>(i)];
      preference y;
      if (x == 0)
        y = preference::first;
      else if (x == 1)
        y = preference::second;
      else if (x == -1 || x == 0.5)
        y = preference::equal;
      else
        throw data_error(data.file, member,
                         "entry " + std::to_string(i) + " is " + std::to_string(x) +
                             ", not a label (0: segment i better, 1: segment i + " +
                             std::to_string(size) + " better, -1: equal)");
      add(i, size, y);
    }
    p.settings_json =
        nlohmann::json{{"label_key", label_key}, {"kind", "labels"}, {"capacity", size}}.dump();
  } else {
    throw data_error(data.file, member,
                     "has " + std::to_string(size) + " values for " + std::to_string(n) +
                         " segments: neither one score per segment (" + std::to_string(n) +
                         ") nor at most one label per pair (" + std::to_string(n / 2) + ")");
  }
  return p;
}

/// Writes `ds` and the labels `p` as a CPL / PLARE segment file: pair k's first segment is
/// stored at k and its second at k + K (K = the number of pairs), so CPL's comparison layout
/// and PLARE's `vlm_label` (K,) give back exactly these pairs. Written: `obs`, `action`,
/// `reward` (zeros when the dataset has none: their loaders index it), `state` (when the
/// dataset has states), `timestep`, `done`,
/// `discount` (float32, as CPL's scripts store them), `vlm_label` (int64, PLARE's key) and
/// `label` (2K float32 scores: 1 for a preferred segment, 0 otherwise, so CPL's
/// `label_key: label` in comparison mode reads the same preferences). Every segment must have
/// the same length (CPL's arrays are (N, L, ...)). Durable: temporary file, fsync, rename.
/// @throws data_error naming `labels_file` and the pair for segments of another length.
template <Real Scalar>
void write_cpl_npz(const std::filesystem::path& file, const trajectory_dataset<Scalar>& ds,
                   const preference_dataset& p, const std::string& labels_file = "labels") {
  const auto K = static_cast<std::int64_t>(p.records.size());
  if (K == 0) throw data_error(labels_file, "pairs", "no pairs to write");
  p.validate_against(ds, labels_file);
  const std::int64_t L = p.records.front().pair.first.length;
  for (std::size_t k = 0; k < p.records.size(); ++k)
    for (const auto* s : {&p.records[k].pair.first, &p.records[k].pair.second})
      if (s->length != L)
        throw data_error(labels_file, "pairs[" + std::to_string(k) + "]",
                         "a segment of " + std::to_string(s->length) +
                             " steps; a CPL file stores segments of one length (" +
                             std::to_string(L) + ", from pair 0)");
  const std::int64_t N = 2 * K, D = ds.observation_dim(), A = ds.action_dim(), S = ds.state_dim();
  std::vector<float> obs, act, rew, st, ts, label_scores(static_cast<std::size_t>(N), 0.f);
  obs.reserve(static_cast<std::size_t>(N * L * D));
  act.reserve(static_cast<std::size_t>(N * L * A));
  const auto* timestep = ds.extras().count("timestep") ? &ds.extras().at("timestep") : nullptr;
  for (int half = 0; half < 2; ++half) {
    for (std::int64_t k = 0; k < K; ++k) {
      const segment_ref& s = half == 0 ? p.records[static_cast<std::size_t>(k)].pair.first
                                       : p.records[static_cast<std::size_t>(k)].pair.second;
      const index begin = ds.episode(s.episode).begin + s.start;
      for (index t = begin; t < begin + L; ++t) {
        for (index r = 0; r < D; ++r) obs.push_back(static_cast<float>(ds.observations()(r, t)));
        for (index r = 0; r < A; ++r) act.push_back(static_cast<float>(ds.actions()(r, t)));
        rew.push_back(ds.has_rewards() ? static_cast<float>(ds.rewards()(0, t)) : 0.f);
        for (index r = 0; r < S; ++r) st.push_back(static_cast<float>(ds.states()(r, t)));
        ts.push_back(timestep ? static_cast<float>((*timestep)(0, t))
                              : static_cast<float>(s.start + (t - begin)));
      }
    }
  }
  std::vector<std::int64_t> vlm(static_cast<std::size_t>(K));
  for (std::int64_t k = 0; k < K; ++k) {
    const auto& r = p.records[static_cast<std::size_t>(k)];
    vlm[static_cast<std::size_t>(k)] = r.value.code();
    if (r.value.value == preference::first) label_scores[static_cast<std::size_t>(k)] = 1.f;
    if (r.value.value == preference::second) label_scores[static_cast<std::size_t>(k + K)] = 1.f;
  }
  std::vector<float> done(static_cast<std::size_t>(N), 0.f),
      discount(static_cast<std::size_t>(N), 1.f);
  npz_writer w;
  w.add<float>("obs", obs, {N, L, D});
  w.add<float>("action", act, {N, L, A});
  w.add<float>("reward", rew,
               {N, L});  // CPL's and PLARE's loaders need it (zeros for a dataset without rewards)
  if (S > 0) w.add<float>("state", st, {N, L, S});
  w.add<float>("timestep", ts, {N, L});
  w.add<float>("done", done, {N});
  w.add<float>("discount", discount, {N});
  w.add<std::int64_t>("vlm_label", vlm, {K});
  w.add<float>("label", label_scores, {N});
  w.write(file);
}

}  // namespace npz
PLARE_END_NAMESPACE

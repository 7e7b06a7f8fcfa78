// SPDX-License-Identifier: MIT
/// @file io/teacher_registry.hpp
/// @brief The teacher registry: teachers by name, each a factory with typed options, as the task
///        registry is for environments. The `plare` program declares `plare label`'s teacher
///        options from these, so a new teacher is one file with its factory and one `add` line.
///
/// @code
/// plare::io::teacher_registry teachers = plare::io::builtin_teachers();
/// nlohmann::json settings;
/// plare::io::teacher_context ctx{ds, 64, seed, tasks, settings};
/// auto t = teachers.make("noisy", {{"accuracy", 0.7002}, {"equal-rate", 0.0303}}, ctx);
/// @endcode
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/teacher_registry.hpp needs the plare::io CMake target (nlohmann-json)"
#endif

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <utility>

#include "plare/core/registry.hpp"
#include "plare/core/sampling.hpp"
#include "plare/env/any_environment.hpp"
#include "plare/teacher/any_teacher.hpp"
#include "plare/teacher/noisy.hpp"
#include "plare/teacher/oracle.hpp"
#include "plare/teacher/regret.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The segments registered teachers label: views into a double dataset (as `plare label` loads).
using teacher_segment = segment_view<double>;

/// What a teacher factory gets beside its options.
struct teacher_context {
  const trajectory_dataset<double>& dataset;  ///< the data being labelled (calibration samples it)
  index segment_length;
  std::uint64_t seed;          ///< the run's seed (calibration uses its own stream of it)
  const task_registry& tasks;  ///< for scores that need the task (its expert)
  /// The factory writes everything that defines the teacher here; it is stored with the labels
  /// and compared when a store is resumed.
  nlohmann::json& settings;
};

using teacher_registry = registry<any_teacher<teacher_segment>(const teacher_context&)>;

/// A per-segment score chosen at run time (the oracle's callable).
struct any_score {
  std::function<double(const teacher_segment&)> f;
  std::string label;
  /// Scores that cost work per state (regret) compute it for these pairs on worker threads.
  std::function<void(std::span<const pair_ref>)> prefetch;
  double operator()(const teacher_segment& s) const { return f(s); }
  std::string name() const { return label; }
};

namespace detail {
/// The oracle score named by option `score`: "return", "expert" (agreement with the task's
/// scripted expert) or "regret" (CPL's: return + V(last) - V(first), V by rolling the expert out
/// from the stored state with discount `value_discount`).
inline any_score make_score(const std::string& which, const teacher_context& c,
                            double value_discount = 0.99, int value_rollouts = 0,
                            double value_noise = 0.3,
                            extra_rollouts_at value_at = extra_rollouts_at::every_state) {
  if (which == "return") {
    if (!c.dataset.has_rewards()) throw usage_error("score", "return needs a dataset with rewards");
    return {[](const teacher_segment& s) { return partial_return{}(s); }, "return", {}};
  }
  if (c.dataset.task.empty())
    throw usage_error("score", which + " needs the dataset's task name, and its manifest has none");
  const auto& task = c.tasks.find(c.dataset.task);
  if (which == "regret" || which == "advantage") {
    if (!c.dataset.has_rewards())
      throw usage_error("score", which + " needs a dataset with rewards");
    task_options topt;  // the horizon the data were made with: V runs to the episode's end
    const auto gen = nlohmann::json::parse(c.dataset.generator_json, nullptr, false);
    if (gen.is_object() && gen.contains("episode_length"))
      topt.episode_length = gen["episode_length"].get<index>();
    auto value = std::make_shared<const rollout_value<double>>(
        c.dataset, [&task, topt] { return task.make_environment(topt); },
        task.policies.at("expert"), value_discount, value_rollouts, value_noise, value_at);
    auto prefetch = [value](std::span<const pair_ref> pairs) {
      value->prefetch(value->segment_ends(pairs));
    };
    if (which == "advantage") {
      advantage_score<double> score{value};
      return {[score](const teacher_segment& s) { return score(s); }, "advantage", prefetch};
    }
    regret_score<double> score{value};
    return {[score](const teacher_segment& s) { return score(s); }, "regret", prefetch};
  }
  auto env = std::make_shared<any_environment>(task.make_environment({}));
  auto expert = std::make_shared<scripted_policy>(task.policies.at("expert")(*env));
  auto ref = [expert](const_vector_ref<double> obs, vector_ref<double> a) { expert->act(obs, a); };
  return {[ref](const teacher_segment& s) {
            return reference_agreement<decltype(ref)>{ref, "expert"}(s);
          },
          "agreement(expert)",
          {}};
}

inline std::vector<option_spec> oracle_options() {
  return {text_option("score",
                      "oracle score: return (sum of true rewards), expert (agreement with the "
                      "task's expert) or regret "
                      "(CPL's: return + V(last) - V(first), V by rolling the expert out from the "
                      "stored state) or advantage "
                      "(discounted: sum gamma^t r_t + gamma^(L-1) V(last) - V(first), the expert's "
                      "advantage summed)",
                      "return", {"return", "expert", "regret", "advantage"}),
          real_option("tolerance", "score differences up to this are equal", 0.0, 0.0),
          real_option("value-discount", "regret, advantage: discount of the expert's rollout value",
                      0.99, 0, 1),
          integer_option("value-rollouts",
                         "regret, advantage: V(s) is the best return of the expert's rollout and "
                         "this many more with action noise (each a lower bound on the optimal "
                         "value: the dynamics are deterministic); costs 1 + this many rollouts a "
                         "state",
                         0, 0),
          real_option("value-noise", "regret, advantage: std of the extra rollouts' action noise",
                      0.3, 0),
          text_option("value-rollouts-at",
                      "regret, advantage: the states the extra rollouts run from: every, or "
                      "failures (only where the expert's own rollout does not reach success; "
                      "elsewhere V is that rollout's return)",
                      "every", {"every", "failures"})};
}

/// The oracle's score, and its settings (value_discount only for regret, so stores made before
/// the option still resume).
inline any_score make_oracle_score(const option_values& o, const teacher_context& c) {
  const auto rollouts = static_cast<int>(o.integer("value-rollouts"));
  const bool valued = o.text("score") == "regret" || o.text("score") == "advantage";
  if (rollouts > 0 && !valued)
    throw usage_error("value-rollouts",
                      "applies to the regret and advantage scores, not to " + o.text("score"));
  const bool at_failures = o.text("value-rollouts-at") == "failures";
  if (at_failures && rollouts == 0)
    throw usage_error("value-rollouts-at",
                      "failures says where the extra rollouts run, and --value-rollouts is 0");
  auto score =
      make_score(o.text("score"), c, o.real("value-discount"), rollouts, o.real("value-noise"),
                 at_failures ? extra_rollouts_at::policy_failures : extra_rollouts_at::every_state);
  c.settings["score"] = o.text("score");
  c.settings["tolerance"] = o.real("tolerance");
  if (valued) c.settings["value_discount"] = o.real("value-discount");
  // recorded only when used, so stores made before the option (one rollout a state) resume
  if (rollouts > 0) {
    c.settings["value_rollouts"] = rollouts;
    c.settings["value_noise"] = o.real("value-noise");
    if (at_failures) c.settings["value_rollouts_at"] = "failures";  // absent: every state
  }
  return score;
}
}  // namespace detail

/// The ground-truth oracle: options score, tolerance.
inline teacher_registry::entry oracle_teacher_entry() {
  return {"oracle", "ground truth: compares the true score of the two segments",
          detail::oracle_options(), [](const option_values& o, const teacher_context& c) {
            c.settings["teacher"] = "oracle";
            oracle_teacher<any_score> oracle(detail::make_oracle_score(o, c), o.real("tolerance"));
            return any_teacher<teacher_segment>(std::move(oracle));
          }};
}

/// The noisy teacher over the oracle (VLM-like errors), optionally calibrated to a target
/// accuracy and equal rate on pairs drawn from their own stream of the seed.
inline teacher_registry::entry noisy_teacher_entry() {
  auto opts = detail::oracle_options();
  opts.push_back(real_option("accuracy",
                             "calibrate to this accuracy on non-equal labels (e.g. 0.7002)",
                             std::nullopt, 0, 1));
  opts.push_back(real_option("equal-rate", "calibrate to this share of equal labels (e.g. 0.0303)",
                             std::nullopt, 0, 1));
  opts.push_back(
      real_option("temperature", "Bradley-Terry temperature on the score difference", 0.0, 0.0));
  opts.push_back(
      real_option("equal-threshold", "|score difference| below this is equal", 0.0, 0.0));
  opts.push_back(real_option("flip", "probability of flipping a label", 0.0, 0, 1));
  opts.push_back(real_option("position-bias",
                             "in [-1, 1], probability of answering first (<0) or second (>0)", 0.0,
                             -1, 1));
  opts.push_back(integer_option("calibration-pairs", "pairs sampled to calibrate on", 5000, 1));
  opts.push_back(text_option("equal-model",
                             "calibrated: equal labels on the smallest true gaps (gap), on random "
                             "pairs (random), or half each (mix)",
                             "gap", {"gap", "random", "mix"}));
  return {
      "noisy",
      "VLM-like errors over the oracle: equal threshold, temperature, flips, position bias",
      std::move(opts), [](const option_values& o, const teacher_context& c) {
        c.settings["teacher"] = "noisy";
        oracle_teacher<any_score> oracle(detail::make_oracle_score(o, c), o.real("tolerance"));
        noise_model m;
        m.temperature = o.real("temperature");
        m.equal_threshold = o.real("equal-threshold");
        m.flip = o.real("flip");
        m.position_bias = o.real("position-bias");
        if (o.has("accuracy") != o.has("equal-rate"))
          throw usage_error(o.has("accuracy") ? "equal-rate" : "accuracy",
                            "calibration needs both accuracy and equal-rate");
        if (o.has("accuracy")) {
          // calibrate on pairs drawn from their own stream, apart from the pairs being labelled
          const auto n = static_cast<index>(o.integer("calibration-pairs"));
          auto g = rng::stream(c.seed, 0xCA11B4A7E);
          const auto pairs = sample_uniform_pairs(c.dataset, n, c.segment_length, g);
          if (oracle.scorer().prefetch) oracle.scorer().prefetch(pairs);
          const auto d = score_differences(oracle, c.dataset, std::span<const pair_ref>(pairs));
          const auto em = parse_equal_label_model(o.text("equal-model"), "equal-model");
          m = calibrate_noise(d, o.real("accuracy"), o.real("equal-rate"), m.flip, m.position_bias,
                              em);
          c.settings["calibrated_to"] = {
              {"accuracy", o.real("accuracy")}, {"equal_rate", o.real("equal-rate")}, {"pairs", n}};
          // gap, the model stores made before the option have, is recorded by its absence
          if (em != equal_label_model::gap) c.settings["equal_model"] = o.text("equal-model");
        } else if (o.text("equal-model") != "gap") {
          throw usage_error("equal-model", "needs accuracy and equal-rate (it is a calibration)");
        }
        c.settings["noise"] = {{"temperature", m.temperature},
                               {"equal_threshold", m.equal_threshold},
                               {"flip", m.flip},
                               {"position_bias", m.position_bias}};
        if (m.equal_probability > 0) c.settings["noise"]["equal_probability"] = m.equal_probability;
        return any_teacher<teacher_segment>(
            noisy_teacher<oracle_teacher<any_score>>(std::move(oracle), m));
      }};
}

/// Adds the shipped teachers: oracle, noisy.
inline void register_teachers(teacher_registry& r) {
  r.add(oracle_teacher_entry());
  r.add(noisy_teacher_entry());
}

/// A registry holding the shipped teachers.
inline teacher_registry builtin_teachers() {
  teacher_registry r("teacher", "teacher");
  register_teachers(r);
  return r;
}

}  // namespace io
PLARE_END_NAMESPACE

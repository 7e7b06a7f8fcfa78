// SPDX-License-Identifier: MIT
// `plare train`: CPL or BC on a trajectory dataset and its preference labels, with CPL's
// two-phase schedule, a progress bar, checkpoints in OUT/checkpoint (resumed when present) and
// an optional evaluation of the trained policy on the dataset's task. The paper's baselines
// (issue 19) run the same way: --algo sft (CPL's SFT), iql (IQL on the dataset's rewards) and
// rlvlmf (RL-VLM-F: a reward model on the labels, then IQL on the relabelled segments).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <plare/eval/evaluate.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/train/callbacks.hpp>
#include <plare/io/checkpoint.hpp>
#include <plare/train/guard.hpp>
#include <plare/embed/similarity.hpp>
#include <plare/train/iql.hpp>
#include <plare/train/validation.hpp>

#include "cli.hpp"
#include "guards.hpp"
#include "components.hpp"
#include "csv_log.hpp"
#include "datasets.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::train_cmd {

namespace fs = std::filesystem;

/// Defaults are PLARE's (algorithm.md B.3, `plare::paper`); the dropout defaults to PLARE's
/// value for the dataset's task.
struct train_options {
  std::string dataset, labels, out;
  std::string
      label_key;  ///< the labels a dataset file (CPL .npz) carries, when --labels is not given
  std::string algo = "cpl";
  std::string filter = "ignore-equal";
  std::string hidden = "512,512";
  std::string bc_data = "all";
  std::string alpha = "0.1";  ///< a number, or "auto" (chosen at the end of BC: alpha_target)
  /// --alpha auto's median |A|. 2.3 is the |A| of CPL's own MetaWorld data (action noise 0.3)
  /// at CPL's alpha = 0.1 (issue 25): there the mean biased logit is about -(1 - lambda) 2.3 =
  /// -1.2 at lambda = 0.5, well inside the loss's unsaturated range |logit| < 4.6.
  double alpha_target = 2.3;
  bool alpha_target_given = false;
  double val_fraction = 0.1;
  long long log_every = 100;
  std::optional<double> dropout;  ///< unset: plare::paper::dropout(task)
  double bias = 0.5, discount = 1.0, bc_coeff = 0.0, lr = plare::paper::lr, weight_decay = 0.0;
  long long bc_steps = plare::paper::bc_steps, steps = plare::paper::steps,
            batch = plare::paper::batch;
  long long warmup = plare::paper::warmup_steps, checkpoint_every = 1000;
  bool scale_schedule = false;
  bool bc_steps_given = false, warmup_given = false;
  long long eval_episodes = plare::paper::eval_episodes;
  long long eval_every = plare::paper::eval_every;  ///< 0: evaluate only at the end
  std::uint64_t seed = 0;
  bool force = false;  ///< replace whatever is at --out instead of resuming or refusing
  bool lr_given = false, filter_given = false;
  long long stop_at =
      0;  ///< > 0: stop after this many updates in total, with a checkpoint (a run in pieces)
  // the baselines (issue 19): PLARE's configs/rlvlmf.yaml
  long long reward_steps = 50000, reward_ensemble = 1, iql_batch = 96;
  std::string reward_hidden = "512,512", critic_hidden = "512,512";
  double expectile = 0.7, beta = 1.0 / 3.0, iql_discount = 0.99, polyak = 0.005, critic_lr = 3e-4;
  std::optional<double>
      reward_scale;  ///< unset: paper::reward_scale(task) for iql's true rewards, else 1
  bool whole_dataset = false;
  std::string rewards = "dataset";  ///< iql: the dataset's rewards, or "similarity" (an Embedder's)
  std::string precision = "fp32";   ///< the policy's training products: fp32 or bf16 (issue 17)
  std::string embedder = "point-mass-progress";
  std::string task_text = "the point is at the goal";
  long long clip = 1;
};

bool is_iql(const std::string& algo) { return algo == "iql" || algo == "rlvlmf"; }

/// Runs a callback's hooks and adds the time they take to `seconds`, so the training rate can
/// exclude evaluation and checkpoint writes.
template <class C>
struct timed {
  C& inner;
  double& seconds;
  template <class F>
  void time(F&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  template <class T>
  void on_begin(T& t) {
    if constexpr (requires { inner.on_begin(t); }) time([&] { inner.on_begin(t); });
  }
  template <class T>
  void on_step(T& t, const plare::step_stats& st) {
    if constexpr (requires { inner.on_step(t, st); }) time([&] { inner.on_step(t, st); });
  }
  template <class T>
  void on_end(T& t) {
    if constexpr (requires { inner.on_end(t); }) time([&] { inner.on_end(t); });
  }
};

std::vector<plare::index> parse_sizes(const std::string& text, const char* option) {
  std::vector<plare::index> out;
  std::size_t pos = 0;
  if (text.empty()) throw plare::usage_error(option, "the list of hidden layer sizes is empty");
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    try {
      std::size_t used = 0;
      const long long v = std::stoll(item, &used);
      if (used != item.size() || v <= 0) throw std::invalid_argument("bad");
      out.push_back(static_cast<plare::index>(v));
    } catch (const std::exception&) {
      throw plare::usage_error(option,
                               "'" + item + "' in '" + text + "' is not a positive layer size");
    }
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

/// --alpha: a positive number or "auto".
double parse_alpha(const std::string& text, bool& is_auto) {
  is_auto = text == "auto";
  if (is_auto)
    return 0.1;  // CPL's alpha until the end of the BC phase (it scales nothing that is used there)
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;  // sign and range: train_config::validate
  } catch (const std::exception&) {
  }
  throw plare::usage_error("--alpha", "'" + text + "' is neither a number nor 'auto'");
}

/// The configuration without `steps`, which a resumed run may extend; except for iql and
/// rlvlmf, whose cosine schedule spans `steps` (another length would change the rates of the
/// updates already run: such a run is refused, not silently made different).
nlohmann::json resumable_part(const plare::train_config& c) {
  auto j = plare::io::config_to_json(c);
  if (c.algo != plare::algorithm::iql && c.algo != plare::algorithm::rlvlmf) j.erase("steps");
  if (c.alpha_target > 0) j.erase("alpha");  // --alpha auto: the checkpoint holds the chosen one
  return j;
}

/// The latest training-log window (the summary reports its training accuracy).
struct window_state {
  plare::step_stats mean{};
  bool any = false;
};

/// The training log's open window (the updates since its last line: their sums, count and
/// last step), kept in every checkpoint's extra as "log_window", so a run killed mid-window and
/// resumed logs the lines an unbroken run logs (the sums are doubles: JSON keeps them exactly).
template <class Logger>
nlohmann::json open_window_json(const Logger& w) {
  nlohmann::json sum = nlohmann::json::array();
  for (const auto field : Logger::averaged) sum.push_back(w.sum.*field);
  return {{"count", w.count},
          {"sum", std::move(sum)},
          {"last",
           {{"step", w.last_.step},
            {"phase", w.last_.phase},
            {"bc_phase", w.last_.bc_phase},
            {"alpha", w.last_.alpha}}}};
}
/// Restores what `open_window_json` wrote (a checkpoint from before it has none: the window
/// starts empty, as it did then).
/// @throws plare::data_error naming the manifest and the field.
template <class Logger>
void restore_open_window(Logger& w, const nlohmann::json& j, const std::string& manifest) {
  if (j.is_null()) return;
  const std::string field = "extra.log_window";
  try {
    const auto& sum = j.at("sum");
    constexpr std::size_t n = std::size(Logger::averaged);
    if (!(sum.is_array() && sum.size() == n))
      throw plare::data_error(manifest, field + ".sum",
                              "must be an array of " + std::to_string(n) + " numbers");
    for (std::size_t k = 0; k < n; ++k) w.sum.*Logger::averaged[k] = sum[k].get<double>();
    const auto& last = j.at("last");
    w.last_.step = last.at("step").get<plare::index>();
    w.last_.phase = last.at("phase").get<plare::index>();
    w.last_.bc_phase = last.at("bc_phase").get<bool>();
    w.last_.alpha = last.at("alpha").get<double>();
    w.count = j.at("count").get<plare::index>();
    if (w.count < 0) throw plare::data_error(manifest, field + ".count", "must be >= 0");
  } catch (const nlohmann::json::exception& e) {
    throw plare::data_error(manifest, field,
                            std::string("is not a training-log window: ") + e.what());
  }
}

/// Between the log and the saver: puts the open window into the saver's extra before each
/// checkpoint it writes (the log's callback runs first, so a line just written leaves it empty).
template <class Logger, class Saver>
struct keep_open_window {
  const Logger& log;
  Saver& saver;
  template <class T>
  void on_step(T&, const plare::step_stats& st) {
    if (saver.saves_after(st.step)) saver.extra["log_window"] = open_window_json(log);
  }
  template <class T>
  void on_end(T&) {
    saver.extra["log_window"] = open_window_json(log);
  }
};

/// One training-log record: the mean over a window of updates (log_window_every).
nlohmann::json window_json(const plare::step_stats& m, plare::index count, double alpha,
                           const char* phase) {
  return {{"step", m.step + 1},
          {"updates", count},
          {"phase", phase},
          {"loss", m.loss},
          {"cpl_loss", m.cpl_loss},
          {"bc_loss", m.bc_loss},
          {"accuracy", m.accuracy},
          {"lr", m.lr},
          {"alpha", alpha},
          {"score_mean", m.score_mean},
          {"score_std", m.score_std},
          {"logit_mean", m.logit_mean},
          {"saturated", m.saturated},
          {"grad_norm", m.grad_norm},
          {"reward_loss", m.reward_loss},
          {"value_loss", m.value_loss},
          {"q_loss", m.q_loss},
          {"advantage_mean", m.advantage_mean},
          {"weight_mean", m.weight_mean}};
}

/// Keeps the lines of a JSONL log up to `step` (a resumed run recomputes the rest, and a line torn
/// by a crash is dropped) by cutting the file back after the last kept line: an appended log is
/// never rewritten from the start (io/durable.hpp). Returns the kept records.
std::vector<nlohmann::json> keep_log_until(const fs::path& file, plare::index step) {
  std::vector<nlohmann::json> kept;
  std::uint64_t keep = 0;
  if (step > 0 && fs::exists(file)) {
    std::ifstream in(file, std::ios::binary);
    std::uint64_t offset = 0;
    for (std::string line; std::getline(in, line);) {
      const bool whole = !in.eof();
      offset += line.size() + (whole ? 1 : 0);
      if (!whole) break;
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.is_object() || !j.contains("step") ||
          !j["step"].is_number_integer())
        break;
      if (j["step"].get<plare::index>() > step) break;
      kept.push_back(std::move(j));
      keep = offset;
    }
  }
  fs::create_directories(file.parent_path());
  plare::io::truncate_log(file, keep);
  return kept;
}

/// The saturation warning (issue 25): names the numbers and the options that change them.
std::string saturation_message(const plare::step_stats& m, plare::index count,
                               const plare::train_config& c, bool is_auto) {
  char head[512];
  std::snprintf(head, sizeof head,
                "at step %lld, %.0f%% of the labelled pairs (mean of the last %lld updates) have "
                "|biased logit| > %.1f, "
                "the CPL loss's saturation level (ln 99): mean biased logit %.2f; segment scores A "
                "= alpha * sum log pi "
                "%.2f +- %.2f at alpha %.4g, bias %.2f. ",
                static_cast<long long>(m.step + 1), 100.0 * m.saturated,
                static_cast<long long>(count), plare::cpl_saturation_logit, m.logit_mean,
                m.score_mean, m.score_std, c.cpl.alpha, c.cpl.contrastive_bias);
  std::string s = head;
  if (m.logit_mean < 0) {
    s += "The loss is then linear in the scores: every update raises the preferred segment's "
         "likelihood and lowers the "
         "other's by the same amount, whatever the pair. |A| grows with alpha, the segment length "
         "and the data's action "
         "noise. ";
    char fix[256];
    const double a = m.score_mean != 0 ? c.cpl.alpha * 2.3 / std::abs(m.score_mean) : c.cpl.alpha;
    if (is_auto)
      std::snprintf(fix, sizeof fix, "Lower --alpha-target (now %.3g), or raise --bias towards 1.",
                    c.alpha_target);
    else
      std::snprintf(fix, sizeof fix,
                    "Use --alpha auto (median |A| = --alpha-target, default 2.3), or a smaller "
                    "--alpha (about %.2g gives "
                    "|A| near 2.3), or --bias nearer 1.",
                    a);
    s += fix;
  } else {
    s += "The pairs are fit with a wide margin and give almost no gradient: compare the held-out "
         "accuracy "
         "(--val-fraction) with the training accuracy for overfitting; a smaller --alpha (or "
         "--alpha auto) or more "
         "labels keep the loss informative.";
  }
  return s;
}

/// CPL's evaluation schedule (algorithm.md B.4): with --eval-every K, the policy is evaluated at
/// step 0 and every K updates on E fresh episodes of the dataset's task, and each point is
/// appended to OUT/evaluations.jsonl, which `plare report` reads. The point at step s draws its
/// start states from `evaluation_seed(seed, s)`: points differ from each other (CPL's max over an
/// 8-point window sees 8 x E starts) and the same run seed repeats them. A resumed run keeps the
/// points up to its checkpoint and recomputes the rest (evaluation is deterministic).
class evaluation_log {
 public:
  evaluation_log(const train_options& o, const std::string& task, fs::path file,
                 plare::index resumed_from, plare::preference_evaluator<float>* val,
                 plare::preference_evaluator<float>* train_sample)
      : every_(o.eval_every),
        episodes_(o.eval_episodes),
        seed_(o.seed),
        file_(std::move(file)),
        val_(val),
        train_sample_(train_sample) {
    // no evaluation with --eval-episodes 0, or on a task this program cannot run (a dataset
    // from elsewhere): training goes on, the summary has no curve
    if (every_ <= 0 || episodes_ <= 0 || !plare_cli::tasks().contains(task)) {
      every_ = 0;
      return;
    }
    // one environment per training thread, kept for every point (episodes reset them;
    // evaluate_policy_parallel uses at most one per episode)
    for (int i = 0; i < plare::training_threads(); ++i)
      envs_.push_back(plare_cli::tasks().find(task).make_environment({}));
    fs::create_directories(file_.parent_path());
    // an appended log: on resume cut it back after the last point at or before the checkpoint
    // (later points, and a line a kill cut short, are recomputed), never rewritten from the start
    std::uint64_t keep = 0;
    if (resumed_from > 0 && fs::exists(file_)) {
      std::ifstream in(file_, std::ios::binary);
      std::uint64_t offset = 0;
      for (std::string line; std::getline(in, line);) {
        const bool whole = !in.eof();
        offset += line.size() + (whole ? 1 : 0);
        if (!whole) break;
        try {
          if (nlohmann::json::parse(line).at("step").get<plare::index>() > resumed_from) break;
        } catch (const std::exception&) {
          break;
        }
        keep = offset;
      }
    }
    plare::io::truncate_log(file_, keep);
    // the same points as CSV (evaluations.csv), cut back the same way
    csv_file_ = file_.parent_path() / "evaluations.csv";
    plare_cli::keep_csv_until(csv_file_, plare_cli::evaluation_csv_columns(),
                              static_cast<double>(resumed_from));
  }

  template <class Trainer>
  void on_begin(Trainer& t) {
    if (every_ > 0 && t.step() == 0) record(t, 0);
  }
  template <class Trainer>
  void on_step(Trainer& t, const plare::step_stats& st) {
    if (every_ > 0 && (st.step + 1) % every_ == 0) record(t, st.step + 1, &st);
  }

 private:
  template <class Trainer>
  void record(Trainer& t, plare::index step, const plare::step_stats* st = nullptr) {
    const std::uint64_t seed = plare::evaluation_seed(seed_, static_cast<std::uint64_t>(step));
    const auto r = plare::evaluate_policy_parallel(
        t.policy(), std::span<plare::any_environment>(envs_), episodes_, seed);
    nlohmann::json j{{"step", step},
                     {"episodes", episodes_},
                     {"seed", seed},
                     {"success_rate", r.success_rate},
                     {"mean_return", r.mean_return}};
    // whether the preferences generalise: held-out accuracy beside the training accuracy
    if (val_ && val_->size() > 0) {
      const auto v = (*val_)(t.policy(), t.config().cpl);
      j["val_accuracy"] = v.accuracy;
      j["val_loss"] = v.loss;
      j["val_pairs"] = v.pairs;
      j["train_accuracy_eval_mode"] = (*train_sample_)(t.policy(), t.config().cpl).accuracy;
    }
    // CPL's logged accuracy: the batch of this update (a window mean would differ after a resume)
    if (st) j["train_accuracy"] = st->accuracy;
    plare::io::append_log_line(file_, j.dump());
    plare::io::append_log_line(csv_file_,
                               plare_cli::csv_line({std::to_string(step), std::to_string(episodes_),
                                                    plare_cli::csv_number(r.success_rate),
                                                    plare_cli::csv_number(r.mean_return)}));
  }

  plare::index every_, episodes_;
  std::uint64_t seed_;
  fs::path file_, csv_file_;
  plare::preference_evaluator<float>* val_;
  plare::preference_evaluator<float>* train_sample_;
  std::vector<plare::any_environment> envs_;
};

/// The progress bar's text: the phase (the algorithm's name for it) and smoothed loss and accuracy.
struct progress_cb {
  plare_cli::progress* bar;
  plare::step_stats* last;
  double *loss, *acc;
  template <class T>
  void on_step(T& t, const plare::step_stats& s) {
    *last = s;
    // exponential averages: a readable bar, not one batch's noise
    *loss = s.step == 0 ? s.loss : 0.98 * *loss + 0.02 * s.loss;
    *acc = s.step == 0 ? s.accuracy : 0.98 * *acc + 0.02 * s.accuracy;
    char text[128];
    const std::string phase = t.algorithm().phase_name(s.phase);
    if (phase == "cpl")
      std::snprintf(text, sizeof text, "cpl loss %.4f acc %.3f sat %.2f", *loss, *acc, s.saturated);
    else if (phase == "iql")
      std::snprintf(text, sizeof text, "iql actor %.4f q %.4f v %.5f", *loss, s.q_loss,
                    s.value_loss);
    else
      std::snprintf(text, sizeof text, "%-3s loss %.4f acc %.3f", phase.c_str(), *loss, *acc);
    bar->update(static_cast<long long>(s.step) + 1, text);
  }
};

/// --stop-at: ends the run after update N (the saver's on_end writes the checkpoint), as if it
/// had been interrupted there; the schedule stays the one of --steps.
struct stop_at_step {
  plare::index at = 0;
  bool stop = false;
  template <class T>
  void on_step(T& t, const plare::step_stats&) {
    stop = at > 0 && t.step() >= at;
  }
  bool should_stop() const noexcept { return stop; }
};

/// Says once how --alpha auto chose alpha (trainers with a CPL temperature).
struct alpha_note {
  bool announced = false;
  template <class T>
  void on_step(T& tr, const plare::step_stats&) {
    if constexpr (requires { tr.alpha_state(); }) {
      const auto& a = tr.alpha_state();
      if (announced || !a.chosen || a.segments == 0) return;
      announced = true;
      char text[256];
      std::snprintf(
          text, sizeof text,
          "alpha auto: median |sum log pi| %.4g over %lld segments after %lld updates: alpha %.4g",
          a.median_abs_sum, static_cast<long long>(a.segments), static_cast<long long>(a.at_step),
          a.alpha);
      plare_cli::say(text);
    }
  }
};

/// The training configuration of the options, checked (the dropout default is the task's):
/// what `plare train` runs, and what `plare run` checks before anything runs (preflight).
struct built_config {
  plare::train_config c;
  bool alpha_auto = false;
  nlohmann::json schedule;
};
built_config build_config(const train_options& o, const std::string& task, bool announce) {
  plare::train_config c;
  for (auto a : {plare::algorithm::cpl, plare::algorithm::bc, plare::algorithm::sft,
                 plare::algorithm::iql, plare::algorithm::rlvlmf})
    if (o.algo == plare::to_string(a)) c.algo = a;
  c.reward_steps = o.reward_steps;
  c.reward_hidden = parse_sizes(o.reward_hidden, "--reward-hidden");
  c.reward_ensemble = o.reward_ensemble;
  c.critic_hidden = parse_sizes(o.critic_hidden, "--critic-hidden");
  c.expectile = o.expectile;
  c.beta = o.beta;
  c.iql_discount = o.iql_discount;
  c.polyak = o.polyak;
  c.critic_lr = o.critic_lr;
  c.iql_batch = o.iql_batch;
  // the task's scale is for its own rewards; a reward model's or an embedder's keep theirs
  c.reward_scale = o.reward_scale                              ? *o.reward_scale
                   : o.algo == "iql" && o.rewards == "dataset" ? plare::paper::reward_scale(task)
                                                               : 1.0;
  c.whole_dataset = o.whole_dataset;
  if (o.rewards == "similarity")
    c.rewards = "similarity:" + o.embedder + ":clip" + std::to_string(o.clip) + ":" + o.task_text;
  c.hidden = parse_sizes(o.hidden, "--hidden");
  c.precision = plare::parse_precision(o.precision, "--precision");
  c.dropout = o.dropout ? *o.dropout : plare::paper::dropout(task);
  bool alpha_auto = false;
  c.cpl = {.alpha = parse_alpha(o.alpha, alpha_auto),
           .contrastive_bias = o.bias,
           .discount = o.discount};
  if (alpha_auto)
    c.alpha_target = o.alpha_target;
  else if (o.alpha_target_given)
    throw plare::usage_error("--alpha-target",
                             "is used only with --alpha auto (now --alpha " + o.alpha + ")");
  c.bc_coeff = o.bc_coeff;
  c.bc_on = o.bc_data == "pos" ? plare::bc_data::preferred : plare::bc_data::all;
  c.bc_steps = o.bc_steps;
  c.steps = o.steps;
  c.batch = o.batch;
  c.lr = !o.lr_given && is_iql(o.algo)
             ? 3e-4
             : o.lr;  // IQL's Adam rate (rlvlmf.yaml) unless --lr is given
  c.weight_decay = o.weight_decay;
  c.warmup_steps = o.warmup;
  c.seed = o.seed;
  nlohmann::json schedule = {{"scaled", false}};
  if (o.scale_schedule) {
    // PLARE's proportions for this many steps; explicitly given --bc-steps / --warmup are kept
    plare::train_config scaled = c;
    scaled.scale_schedule(c.steps);
    if (!o.bc_steps_given) c.bc_steps = scaled.bc_steps;
    if (!o.warmup_given) c.warmup_steps = scaled.warmup_steps;
    schedule = {
        {"scaled", true}, {"bc_steps", c.bc_steps}, {"warmup", c.warmup_steps}, {"steps", c.steps}};
    if (announce)
      plare_cli::say("schedule scaled to " + std::to_string(c.steps) + " steps: " +
                     std::to_string(c.bc_steps) + " BC steps, " + std::to_string(c.warmup_steps) +
                     " warm-up steps (PLARE: 200000 and 10000 of 500000)");
  }
  try {
    c.validate();
    c.validate_schedule();
  } catch (const plare::usage_error& e) {  // name the command-line flag: bc_steps -> --bc-steps
    std::string flag = "--" + e.option();
    std::replace(flag.begin(), flag.end(), '_', '-');
    if (flag == "--warmup-steps") flag = "--warmup";
    std::string what = e.reason();
    if (flag == "--warmup") what += " (--scale-schedule does this)";
    throw plare::usage_error(flag, what);
  }
  return {c, alpha_auto, schedule};
}

plare_cli::summary run(const train_options& given) {
  if (plare_cli::options().preflight) {  // plare run: the options checked, nothing run
    build_config(given, plare_cli::options().preflight_task, false);
    if (given.log_every <= 0)
      throw plare::usage_error("--log-every",
                               "must be positive, got " + std::to_string(given.log_every));
    if (!(given.val_fraction >= 0 && given.val_fraction < 1))
      throw plare::usage_error("--val-fraction",
                               "must lie in [0, 1), got " + std::to_string(given.val_fraction));
    return {};
  }
  // a plare directory, or a CPL .npz whose own labels serve when --labels is not given (they are
  // then named FILE.npz:KEY wherever the labels are named)
  auto input = plare_cli::load_dataset_input<float>(given.dataset);
  auto ds = std::move(input.ds);  // the carried labels read the file's index, not ds
  plare::io::artifact_info ds_info = input.info, labels_info;
  train_options o = given;
  const bool carried = o.labels.empty();
  if (carried && !input.carried_labels)
    throw plare::usage_error(
        "--labels",
        "is required: " + o.dataset + " is a plare dataset directory, which carries no labels");
  if (!carried && !o.label_key.empty())
    throw plare::usage_error("--label-key",
                             "chooses the labels a dataset file carries; it goes without --labels");
  if (carried) o.labels = input.carried_labels_name(o.label_key);
  if (o.rewards == "similarity") {
    // IQL-CLIP / IQL-RoboCLIP: the rewards are the embedder's similarity to the task text
    if (o.algo != "iql")
      throw plare::usage_error("--rewards", "similarity rewards are for --algo iql");
    if (!plare_cli::tasks().contains(ds.task))
      throw plare::usage_error(
          "--rewards",
          "similarity rewards render the dataset's task, and this program cannot run '" + ds.task +
              "'");
    if (o.embedder != "point-mass-progress")
      throw plare::usage_error("--embedder",
                               "'" + o.embedder +
                                   "' is not built in (point-mass-progress is; a real encoder "
                                   "plugs in as a type with the Embedder members)");
    auto env = plare_cli::tasks().find(ds.task).make_environment({});
    plare::similarity_options so;
    so.clip = static_cast<plare::index>(o.clip);
    const auto r =
        plare::similarity_rewards(ds, env, plare::point_mass_progress_embedder{}, o.task_text, so);
    ds = plare::with_rewards(std::move(ds), r);
  }
  auto built = build_config(o, ds.task, true);
  plare::train_config c = std::move(built.c);
  const bool alpha_auto = built.alpha_auto;
  const nlohmann::json schedule = std::move(built.schedule);

  // the output first (rules, lock), then the inputs, each bound to the other
  auto claimed = plare_cli::claim_output(o.out, "plare.run", true, o.force);
  // where this run writes: --out, or with --force over an existing run folder a staging sibling
  // switched in when the run stops with a checkpoint (finished, SIGINT/SIGTERM, or diverged);
  // until then the old run stays whole, and after a kill -9 the next open removes the staging
  const fs::path run_dir = claimed.staged.empty() ? fs::path(o.out) : claimed.staged;
  plare::stop_on_signal signals;  // from here on SIGINT/SIGTERM end the run with a checkpoint
  const auto prefs = carried ? input.carried_labels(o.label_key, &labels_info)
                             : plare::io::load_preferences(o.labels, &labels_info);
  plare_cli::require_same_input(
      labels_info.manifest.value("/inputs/dataset/digest"_json_pointer, nlohmann::json()),
      ds_info.digest, (fs::path(o.labels) / "manifest.json").string(), "inputs.dataset.digest",
      "the labels were made from another dataset than --dataset " + o.dataset);
  prefs.validate_against(ds, o.labels);
  {
    // weights, gradients and two Adam moments, before allocating them
    double params = 0;
    plare::index in = ds.observation_dim();
    for (plare::index h : c.hidden) {
      params += static_cast<double>(in + 1) * static_cast<double>(h);
      in = h;
    }
    params += static_cast<double>(in + 1) * static_cast<double>(2 * ds.action_dim());
    plare_cli::require_memory(4.0 * sizeof(float) * params, "--hidden", "a network of " + o.hidden);
  }
  // RL-VLM-F as PLARE ran it keeps equal labels as 0.5 soft targets (B.3): soft-equal unless
  // --filter is given
  const std::string filter =
      o.algo == "rlvlmf" && !o.filter_given ? std::string("soft-equal") : o.filter;
  plare::detail::require(
      std::isfinite(o.val_fraction) && o.val_fraction >= 0 && o.val_fraction < 1, "--val-fraction",
      [&] { return "must lie in [0, 1), got " + std::to_string(o.val_fraction); });
  const plare::preference_split split = plare::split_preferences(prefs, o.val_fraction, o.seed);
  const auto pairs = plare::make_training_pairs(
      split.train,
      plare_cli::make_from(plare_cli::label_filters(), filter, plare::option_values{}));
  if (pairs.empty())
    throw plare::usage_error("--filter", filter + " leaves no training pairs in " + o.labels);
  if (o.algo != "iql" && c.batch > static_cast<plare::index>(pairs.size()))
    throw plare::usage_error("--batch", std::to_string(c.batch) +
                                            " pairs per batch is more than the " +
                                            std::to_string(pairs.size()) + " training pairs in " +
                                            o.labels + " (after --filter " + filter + ")");

  const fs::path ckpt = run_dir / "checkpoint", final_ckpt = fs::path(o.out) / "checkpoint";
  bool resumed = false;
  plare::index resumed_from = 0;
  const nlohmann::json inputs = {{"dataset", ds_info.digest},
                                 {"labels", labels_info.digest},
                                 {"config", plare::io::json_digest(resumable_part(c))},
                                 {"filter", filter}};
  // a run folder says what it is from its start (run.json), so a folder killed before its first
  // checkpoint is still recognised as one
  if (!fs::exists(run_dir / "run.json")) {
    fs::create_directories(run_dir);
    plare::io::write_file_atomic(run_dir / "run.json", nlohmann::json{{"format", "plare.run"},
                                                                      {"format_version", 1},
                                                                      {"algo", o.algo},
                                                                      {"task", ds.task},
                                                                      {"dataset", o.dataset},
                                                                      {"labels", o.labels}}
                                                               .dump(2) +
                                                           "\n");
  }
  nlohmann::json stored_window;  // the training log's open window at the checkpoint
  if (plare::io::recover_artifact(ckpt); fs::exists(ckpt)) {
    // a checkpoint that exists is never ignored: it loads, or the run stops saying why
    const auto stored_manifest = plare::io::read_checkpoint_manifest(ckpt);
    const std::string mf = (ckpt / "manifest.json").string();
    const auto stored = plare::io::read_checkpoint_config(ckpt);
    if (resumable_part(stored) != resumable_part(c))
      throw plare::usage_error("--out", o.out + " holds a checkpoint of another configuration (" +
                                            resumable_part(stored).dump() +
                                            "); use another --out directory, or --force");
    const auto rec = stored_manifest.value("inputs", nlohmann::json::object());
    plare_cli::require_same_input(
        rec.value("dataset", nlohmann::json()), ds_info.digest, mf, "inputs.dataset",
        "the checkpoint was trained on another dataset than --dataset " + o.dataset);
    plare_cli::require_same_input(
        rec.value("labels", nlohmann::json()), labels_info.digest, mf, "inputs.labels",
        "the checkpoint was trained on other labels than --labels " + o.labels);
    if (rec.contains("filter") && rec["filter"] != filter)
      throw plare::usage_error(
          "--filter", o.out + " was trained with --filter " + rec["filter"].get<std::string>() +
                          "; resume with it, or use another --out, or --force");
    const auto stored_extra = stored_manifest.value("extra", nlohmann::json::object());
    stored_window = stored_extra.value("log_window", nlohmann::json());
    const double stored_val = stored_extra.value("val_fraction", 0.0);  // before issue 25: no split
    if (stored_val != o.val_fraction)
      throw plare::usage_error("--out", o.out + " holds a checkpoint trained with --val-fraction " +
                                            std::to_string(stored_val) + ", not " +
                                            std::to_string(o.val_fraction) +
                                            "; use another --out directory");
    resumed = true;
  }
  // what the trainer finds wrong with the pairs is a property of the labels file
  auto make_trainer = [&](auto make) {
    try {
      return make();
    } catch (const plare::usage_error& e) {
      if (e.option() == "labels") throw plare::data_error(o.labels, "pairs", e.reason());
      throw;
    }
  };
  const nlohmann::json extra = {{"dataset", o.dataset},
                                {"labels", o.labels},
                                {"filter", filter},
                                {"task", ds.task},
                                {"val_fraction", o.val_fraction}};
  // one body for both trainer types: trainer<float> (cpl, bc, sft), iql_trainer<float> (iql,
  // rlvlmf)
  auto body = [&](auto& t) -> plare_cli::summary {
    if (resumed) {
      plare::io::load_checkpoint(ckpt, t);
      resumed_from = t.step();
      plare_cli::say("resuming " + o.out + " at step " + std::to_string(resumed_from) + " of " +
                     std::to_string(c.steps));
    }

    plare_cli::progress bar("train " + o.algo, static_cast<long long>(c.steps));
    plare::step_stats last;
    double loss_avg = 0, acc_avg = 0;
    progress_cb cb{&bar, &last, &loss_avg, &acc_avg};
    // held-out labels, and a training sample of the same size scored the same way (eval mode)
    const auto val_pairs = plare::make_training_pairs(split.validation, plare::soft_equal{});
    plare::preference_evaluator<float> val(ds, val_pairs);
    std::vector<plare::training_pair> sample;
    if (val.size() > 0) {
      const std::size_t stride =
          std::max<std::size_t>(1, pairs.size() / static_cast<std::size_t>(val.size()));
      for (std::size_t i = 0;
           i < pairs.size() && static_cast<plare::index>(sample.size()) < val.size(); i += stride)
        sample.push_back(pairs[i]);
    }
    plare::preference_evaluator<float> train_sample(ds, sample);

    // the training log: window means of the loss's regime, and the saturation warning (once)
    if (o.log_every <= 0)
      throw plare::usage_error("--log-every",
                               "must be positive, got " + std::to_string(o.log_every));
    const fs::path log_file = run_dir / "train_log.jsonl";
    std::vector<nlohmann::json> log_records = keep_log_until(log_file, resumed_from);
    // CPL's log.csv beside it: its wall time is the training's seconds summed over the run's
    // pieces (a resumed run continues from the last kept line; time lost to a kill is not counted)
    const fs::path csv_file = run_dir / "log.csv";
    const auto csv_kept = plare_cli::keep_csv_until(csv_file, plare_cli::train_csv_columns(),
                                                    static_cast<double>(resumed_from));
    const double wall_offset = csv_kept.empty() ? 0.0 : csv_kept.back().back();
    const auto wall_start = std::chrono::steady_clock::now();
    window_state window;
    std::vector<std::string> warnings;
    auto on_window = [&](const plare::step_stats& m, plare::index count) {
      window.mean = m;
      window.any = true;
      auto j = window_json(m, count, m.alpha, t.algorithm().phase_name(m.phase));
      plare::io::append_log_line(log_file, j.dump());
      const double wall =
          wall_offset +
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
      plare::io::append_log_line(
          csv_file,
          plare_cli::csv_line({std::to_string(m.step + 1), plare_cli::csv_number(m.loss),
                               plare_cli::csv_number(m.accuracy), plare_cli::csv_number(m.bc_loss),
                               plare_cli::csv_number(m.cpl_loss), plare_cli::csv_number(m.lr),
                               plare_cli::csv_number(wall)}));
      log_records.push_back(std::move(j));
      if (!m.bc_phase && m.saturated > 0.5 && warnings.empty()) {
        warnings.push_back(saturation_message(m, count, t.config(), alpha_auto));
        plare_cli::warn(warnings.back());
      }
    };
    plare::log_window_every logger(static_cast<plare::index>(o.log_every), on_window);
    if (resumed) restore_open_window(logger, stored_window, (ckpt / "manifest.json").string());
    alpha_note note;
    plare::io::checkpoint_every<float> saver(o.checkpoint_every, ckpt, extra, inputs);
    evaluation_log evals(o, ds.task, run_dir / "evaluations.jsonl", resumed_from, &val,
                         &train_sample);
    // the finiteness guard runs before the saver: a diverged step is never checkpointed;
    // SIGINT/SIGTERM stop after the current step, and the saver's on_end writes the checkpoint.
    // The logs and the evaluation of a step run before its checkpoint too: a kill between the
    // two leaves the checkpoint one step behind (the step, its log and its point are redone), not
    // a checkpoint at step s with s's evaluation point missing for good
    plare::stop_on_non_finite<float> finite;
    double eval_secs = 0, save_secs = 0;
    timed<plare::io::checkpoint_every<float>> timed_saver{saver, save_secs};
    timed<evaluation_log> timed_evals{evals, eval_secs};
    keep_open_window<decltype(logger), plare::io::checkpoint_every<float>> window_keeper{logger,
                                                                                         saver};
    const auto start = std::chrono::steady_clock::now();
    plare::index ran = 0;
    try {
      stop_at_step stopper{static_cast<plare::index>(o.stop_at)};
      ran = t.run(finite, cb, note, logger, timed_evals, window_keeper, timed_saver, signals,
                  stopper);
    } catch (const plare::training_diverged&) {
      plare_cli::commit_staged(claimed, o.out);  // the new run, with its last good checkpoint
      throw;
    }
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double train_secs = std::max(0.0, secs - eval_secs - save_secs);
    bar.finish();
    if (ran == 0 && !fs::exists(ckpt)) plare::io::save_checkpoint(ckpt, t, extra, inputs);
    plare_cli::commit_staged(claimed, o.out);
    if (signals.signal() != 0)
      throw plare::error(std::string(signals.signal() == SIGINT ? "interrupted (SIGINT)"
                                                                : "terminated (SIGTERM)") +
                         " at step " + std::to_string(t.step()) + " of " + std::to_string(c.steps) +
                         "; checkpoint written to " + final_ckpt.string() +
                         ", rerun the same command" + (o.force ? " without --force" : "") +
                         " to continue");

    nlohmann::json s = {
        {"command", "train"},
        {"out", o.out},
        {"checkpoint", final_ckpt.string()},
        {"algo", o.algo},
        {"filter", filter},
        {"pairs", t.pair_count()},
        {"steps", t.step()},
        {"resumed_from", resumed ? nlohmann::json(resumed_from) : nlohmann::json(nullptr)},
        {"seconds", secs},
        {"train_seconds", train_secs},
        {"eval_seconds", eval_secs},
        {"checkpoint_seconds", save_secs},
        // the training phase alone: setup, evaluation and checkpoint writes excluded
        {"steps_per_second", train_secs > 0 ? static_cast<double>(ran) / train_secs : 0.0},
        {"schedule", schedule},
        {"build", plare_cli::build_summary()},
        {"config", plare::io::config_to_json(t.config())},  // with --alpha auto: the chosen alpha
        {"saturation_logit", plare::cpl_saturation_logit},
        {"log_every", o.log_every},
        {"log_file", (fs::path(o.out) / "train_log.jsonl").string()},
        {"log", log_records},
        {"warnings", warnings}};
    if (!log_records.empty()) s["diagnostics"] = log_records.back();
    if constexpr (requires { t.alpha_state(); }) {
      const auto& a = t.alpha_state();
      nlohmann::json aj = {{"mode", alpha_auto ? "auto" : "fixed"},
                           {"value", t.config().cpl.alpha}};
      if (alpha_auto) {
        aj["target"] = c.alpha_target;
        aj["chosen"] = a.chosen;
        if (a.chosen) {
          aj["median_abs_sum_log_pi"] = a.median_abs_sum;
          aj["chosen_at_step"] = a.at_step;
          if (a.segments > 0) aj["segments"] = a.segments;
        }
      }
      s["alpha"] = aj;
    }
    {
      nlohmann::json vj = {{"fraction", o.val_fraction},
                           {"held_out", split.validation.size()},
                           {"scored_pairs", val.size()}};
      if (val.size() > 0) {
        const auto v = val(t.policy(), t.config().cpl);
        vj["accuracy"] = v.accuracy;
        vj["loss"] = v.loss;
        vj["logit_mean"] = v.logit_mean;
        vj["saturated"] = v.saturated;
        vj["train_accuracy_eval_mode"] = train_sample(t.policy(), t.config().cpl).accuracy;
        if (window.any) vj["train_accuracy"] = window.mean.accuracy;
        char text[200];
        std::snprintf(
            text, sizeof text,
            "held-out preference accuracy %.3f on %lld pairs (training pairs, same scoring: %.3f)",
            v.accuracy, static_cast<long long>(v.pairs),
            vj["train_accuracy_eval_mode"].get<double>());
        plare_cli::say(text);
      }
      s["validation"] = vj;
    }
    if (ran > 0) {
      s["final_loss"] = last.loss;
      s["final_accuracy"] = last.accuracy;
      s["loss_average"] = loss_avg;
      s["accuracy_average"] = acc_avg;
    }
    plare_cli::say("trained " + o.algo + " for " + std::to_string(ran) + " steps (" +
                   std::to_string(t.step()) + " total) on " + std::to_string(t.pair_count()) +
                   " pairs in " + std::to_string(secs).substr(0, 6) + " s; checkpoint " +
                   final_ckpt.string());
    if (o.eval_episodes > 0 && plare_cli::tasks().contains(ds.task)) {
      const auto& task = plare_cli::tasks().find(ds.task);
      // the point after the last step: the same states as an evaluation point there would use
      const std::uint64_t seed =
          plare::evaluation_seed(o.seed, static_cast<std::uint64_t>(t.step()));
      const auto r = plare::evaluate_policy_parallel(
          t.policy(), [&] { return task.make_environment({}); }, o.eval_episodes, seed);
      plare_cli::say("success rate on " + ds.task + ": " +
                     std::to_string(100.0 * r.success_rate).substr(0, 5) + "% over " +
                     std::to_string(o.eval_episodes) + " episodes");
      s["eval"] = {{"task", ds.task},
                   {"episodes", o.eval_episodes},
                   {"seed", seed},
                   {"success_rate", r.success_rate},
                   {"mean_return", r.mean_return}};
    }
    if constexpr (requires { t.algorithm().transitions(); }) {
      // the baselines: the transitions IQL trained on and, for RL-VLM-F, the reward model's
      // held-out preference accuracy (decided labels only)
      const auto& tr = t.algorithm().transitions();
      nlohmann::json ij = {{"transitions", tr.size()},
                           {"dropped_without_next", tr.dropped_without_next},
                           {"whole_dataset", c.whole_dataset},
                           {"relabelled", c.algo == plare::algorithm::rlvlmf}};
      if (c.algo == plare::algorithm::rlvlmf) {
        plare::index decided = 0;
        const double acc = plare::reward_accuracy(t.algorithm().rewards(), ds, val_pairs, &decided);
        plare::index tdecided = 0;
        const double tacc = plare::reward_accuracy(t.algorithm().rewards(), ds, sample, &tdecided);
        ij["reward_model"] = {{"held_out_accuracy", acc},      {"held_out_pairs", decided},
                              {"train_accuracy", tacc},        {"train_pairs", tdecided},
                              {"ensemble", c.reward_ensemble}, {"steps", c.reward_steps}};
        char text[200];
        std::snprintf(text, sizeof text,
                      "reward model: held-out preference accuracy %.3f on %lld decided pairs "
                      "(training sample %.3f)",
                      acc, static_cast<long long>(decided), tacc);
        plare_cli::say(text);
      }
      s["iql"] = ij;
    }
    return s;
  };
  if (is_iql(o.algo)) {
    const auto tp = make_trainer([&] { return plare::make_iql_trainer<float>(c, ds, pairs); });
    return body(*tp);
  }
  const auto tp =
      make_trainer([&] { return std::make_unique<plare::trainer<float>>(c, ds, pairs); });
  return body(*tp);
}

plare_cli::registrar reg{
    {"train", "train a policy with CPL or BC on a dataset and its preference labels",
     [](CLI::App& app) {
       auto o = std::make_shared<train_options>();
       app.add_option("--dataset", o->dataset,
                      "trajectory dataset directory, or a CPL / PLARE .npz segment file")
           ->required();
       app.add_option(
           "--labels", o->labels,
           "preference dataset directory (plare label); optional with an .npz that carries labels");
       app.add_option("--label-key", o->label_key,
                      "without --labels: the .npz key that labels its pairs (segment i against i + "
                      "K): K <= N/2 labels "
                      "0, 1, -1 (PLARE's vlm_label), or N per-segment scores, the higher preferred "
                      "(CPL's rl_sum; "
                      "plare's exported label) (default: vlm_label, then label)");
       app.add_option("--algo", o->algo,
                      "cpl, bc, sft (CPL's SFT: BC on all segments for --bc-steps, then on the "
                      "preferred ones), "
                      "iql (IQL on the dataset's rewards) or rlvlmf (RL-VLM-F: a reward model for "
                      "--reward-steps, "
                      "then IQL on the labelled segments relabelled by it)")
           ->required()
           ->check(CLI::IsMember({"cpl", "bc", "sft", "iql", "rlvlmf"}));
       app.add_option("--reward-steps", o->reward_steps,
                      "rlvlmf: reward-model updates before IQL (within --steps)")
           ->capture_default_str();
       app.add_option("--reward-hidden", o->reward_hidden,
                      "rlvlmf: the reward model's hidden layer sizes")
           ->capture_default_str();
       app.add_option("--reward-ensemble", o->reward_ensemble,
                      "rlvlmf: reward models averaged (PLARE: 1)")
           ->capture_default_str();
       app.add_option("--critic-hidden", o->critic_hidden,
                      "iql, rlvlmf: hidden sizes of V and the Q functions")
           ->capture_default_str();
       app.add_option("--expectile", o->expectile, "iql, rlvlmf: the value's expectile tau")
           ->capture_default_str();
       app.add_option("--beta", o->beta,
                      "iql, rlvlmf: AWR temperature, weights min(exp(adv / beta), 100)")
           ->capture_default_str();
       app.add_option("--iql-discount", o->iql_discount,
                      "iql, rlvlmf: discount gamma of the TD targets")
           ->capture_default_str();
       app.add_option("--polyak", o->polyak, "iql, rlvlmf: target-network rate")
           ->capture_default_str();
       app.add_option("--critic-lr", o->critic_lr,
                      "iql, rlvlmf: Adam rate of the critics and the reward model (constant)")
           ->capture_default_str();
       app.add_option("--iql-batch", o->iql_batch, "iql, rlvlmf: transitions per IQL update")
           ->capture_default_str();
       app.add_option(
              "--reward-scale", o->reward_scale,
              "iql, rlvlmf: IQL's reward is this times the dataset's (or the reward "
              "model's) (default: for --algo iql on the dataset's rewards 0.1 on the Sawyer "
              "tasks, whose MetaWorld rewards lie in [0, 10], as CPL's IQL; 1 otherwise)")
           ->check(CLI::PositiveNumber);
       app.add_option("--precision", o->precision,
                      "the policy's training products: fp32, or bf16 (bf16 operands, float sums, "
                      "float weights and Adam; on oneDNN's AVX512-BF16 kernels where the CPU has "
                      "them, emulated otherwise: plare version says which)")
           ->check(CLI::IsMember({"fp32", "bf16"}))
           ->capture_default_str();
       app.add_option("--rewards", o->rewards,
                      "iql: the dataset's rewards, or similarity: cosine similarity of each step's "
                      "frame (or clip) "
                      "to --task-text under --embedder (IQL-CLIP / IQL-RoboCLIP)")
           ->check(CLI::IsMember({"dataset", "similarity"}))
           ->capture_default_str();
       app.add_option("--embedder", o->embedder,
                      "--rewards similarity: the Embedder (built in: point-mass-progress, a test "
                      "embedder from pixels)")
           ->capture_default_str();
       app.add_option("--task-text", o->task_text,
                      "--rewards similarity: the task description embedded")
           ->capture_default_str();
       app.add_option("--clip", o->clip,
                      "--rewards similarity: frames per embedding (1: a frame, CLIP; more: a clip, "
                      "RoboCLIP)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_flag(
           "--whole-dataset", o->whole_dataset,
           "iql, rlvlmf: IQL on every transition of the dataset, not only the labelled segments'");
       auto* filter_opt =
           app.add_option("--filter", o->filter,
                          "what training does with equal labels: " +
                              plare_cli::describe_entries(plare_cli::label_filters()))
               ->check(CLI::IsMember(plare_cli::entry_names(plare_cli::label_filters())))
               ->capture_default_str();
       app.add_option("--hidden", o->hidden, "hidden layer sizes")->capture_default_str();
       app.add_option("--dropout", o->dropout,
                      "dropout probability in [0, 1) (default: PLARE's for the dataset's task: 0.4 "
                      "drawer-open and "
                      "plate-slide, 0.25 otherwise)");
       app.add_option("--alpha", o->alpha,
                      "CPL temperature alpha, or auto: chosen at the end of the BC phase so the "
                      "policy's median "
                      "|A| = alpha |sum log pi| over the training segments is --alpha-target")
           ->capture_default_str();
       auto* target =
           app.add_option("--alpha-target", o->alpha_target,
                          "median |A| for --alpha auto (2.3: CPL's own data at its alpha 0.1)")
               ->capture_default_str();
       app.add_option("--val-fraction", o->val_fraction,
                      "share of the labels held out (drawn from --seed) for the preference "
                      "accuracy at each "
                      "evaluation; 0: train on all, as before")
           ->capture_default_str();
       app.add_option("--log-every", o->log_every,
                      "updates per training-log record (OUT/train_log.jsonl and --json: window "
                      "means of the loss, "
                      "scores, biased logit, saturated share, gradient norm)")
           ->capture_default_str();
       app.add_option("--bias", o->bias, "CPL contrastive bias lambda in (0, 1]")
           ->capture_default_str();
       app.add_option("--discount", o->discount, "per-step discount gamma in (0, 1] (CPL: 1)")
           ->capture_default_str();
       app.add_option("--bc-coeff", o->bc_coeff, "weight of BC in the CPL phase (CPL-BC)")
           ->capture_default_str();
       app.add_option("--bc-data", o->bc_data, "BC on all segments or the preferred ones (pos)")
           ->check(CLI::IsMember({"all", "pos"}))
           ->capture_default_str();
       app.add_option_function<long long>(
              "--bc-steps", [o](long long v) { o->bc_steps = v, o->bc_steps_given = true; },
              "BC-only steps before CPL (0: no BC phase and, as in CPL, no learning-rate warm-up)")
           ->default_str(std::to_string(o->bc_steps));
       app.add_option("--steps", o->steps, "total number of updates (BC phase included)")
           ->capture_default_str();
       app.add_flag(
           "--scale-schedule", o->scale_schedule,
           "scale the BC phase and the warm-up to PLARE's proportions of --steps (40% and 2%); "
           "an explicit --bc-steps or --warmup is kept");
       app.add_option("--batch", o->batch, "pairs per batch")->capture_default_str();
       auto* lr_opt =
           app.add_option("--lr", o->lr, "Adam learning rate (iql, rlvlmf: 3e-4 unless given)")
               ->capture_default_str();
       app.add_option("--weight-decay", o->weight_decay, "Adam L2 weight decay")
           ->capture_default_str();
       app.add_option_function<long long>(
              "--warmup", [o](long long v) { o->warmup = v, o->warmup_given = true; },
              "linear learning-rate warm-up steps after the BC phase (must end within --steps)")
           ->default_str(std::to_string(o->warmup));
       app.add_option("--stop-at", o->stop_at,
                      "stop after this many updates in total, with a checkpoint, as if interrupted "
                      "there (the "
                      "schedule stays that of --steps); rerun without it to continue")
           ->check(CLI::NonNegativeNumber);
       app.add_option("--checkpoint-every", o->checkpoint_every, "steps between checkpoints")
           ->capture_default_str();
       app.add_option("--eval-every", o->eval_every,
                      "evaluate at step 0 and every K updates into OUT/evaluations.jsonl (plare "
                      "report reads it; "
                      "0: only after training); each point draws fresh start states from the seed "
                      "and its step")
           ->check(CLI::NonNegativeNumber)
           ->capture_default_str();
       app.add_option("--eval-episodes", o->eval_episodes,
                      "episodes per evaluation point, and after training (0: no evaluation)")
           ->capture_default_str();
       app.add_option("--seed", o->seed, "random seed")->capture_default_str();
       app.add_option("--out", o->out, "output directory (its checkpoint/ is resumed when present)")
           ->required();
       app.add_flag("--force", o->force,
                    "replace whatever is at --out instead of resuming it or refusing");
       return [o, target, lr_opt, filter_opt] {
         o->alpha_target_given = target->count() > 0;
         o->lr_given = lr_opt->count() > 0;
         o->filter_given = filter_opt->count() > 0;
         return run(*o);
       };
     }}};

}  // namespace plare_cli::train_cmd

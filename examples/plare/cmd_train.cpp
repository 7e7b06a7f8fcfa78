// SPDX-License-Identifier: MIT
// `plare train`: CPL or BC on a trajectory dataset and its preference labels, with CPL's
// two-phase schedule, a progress bar, checkpoints in OUT/checkpoint (resumed when present) and
// an optional evaluation of the trained policy on the dataset's task.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <plare/eval/evaluate.hpp>
#include <plare/filter/label_filters.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/train/checkpoint.hpp>

#include "cli.hpp"
#include "tasks.hpp"

namespace {

namespace fs = std::filesystem;

/// Defaults are PLARE's (algorithm.md B.3, `plare::paper`); the dropout defaults to PLARE's
/// value for the dataset's task.
struct train_options {
  std::string dataset, labels, out;
  std::string algo = "cpl";
  std::string filter = "ignore-equal";
  std::string hidden = "512,512";
  std::string bc_data = "all";
  std::optional<double> dropout;  ///< unset: plare::paper::dropout(task)
  double alpha = 0.1, bias = 0.5, discount = 1.0, bc_coeff = 0.0, lr = plare::paper::lr, weight_decay = 0.0;
  long long bc_steps = plare::paper::bc_steps, steps = plare::paper::steps, batch = plare::paper::batch;
  long long warmup = plare::paper::warmup_steps, checkpoint_every = 1000;
  bool scale_schedule = false;
  bool bc_steps_given = false, warmup_given = false;
  long long eval_episodes = plare::paper::eval_episodes;
  long long eval_every = plare::paper::eval_every;  ///< 0: evaluate only at the end
  std::uint64_t seed = 0;
};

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
  if (text.empty()) throw plare::config_error(option, "the list of hidden layer sizes is empty");
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    try {
      std::size_t used = 0;
      const long long v = std::stoll(item, &used);
      if (used != item.size() || v <= 0) throw std::invalid_argument("bad");
      out.push_back(static_cast<plare::index>(v));
    } catch (const std::exception&) {
      throw plare::config_error(option, "'" + item + "' in '" + text + "' is not a positive layer size");
    }
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

std::vector<plare::training_pair> filtered_pairs(const plare::preference_dataset& prefs, const std::string& filter) {
  if (filter == "ignore-equal") return plare::make_training_pairs(prefs, plare::ignore_equal{});
  if (filter == "drop-equal") return plare::make_training_pairs(prefs, plare::drop_equal{});
  return plare::make_training_pairs(prefs, plare::soft_equal{});
}

/// The configuration without `steps`, which a resumed run may extend.
nlohmann::json resumable_part(const plare::train_config& c) {
  auto j = plare::config_to_json(c);
  j.erase("steps");
  return j;
}

/// CPL's evaluation schedule (algorithm.md B.4): with --eval-every K, the policy is evaluated at
/// step 0 and every K updates on E fresh episodes of the dataset's task, and each point is
/// appended to OUT/evaluations.jsonl, which `plare report` reads. The point at step s draws its
/// start states from `evaluation_seed(seed, s)`: points differ from each other (CPL's max over an
/// 8-point window sees 8 x E starts) and the same run seed repeats them. A resumed run keeps the
/// points up to its checkpoint and recomputes the rest (evaluation is deterministic).
class evaluation_log {
 public:
  evaluation_log(const train_options& o, const std::string& task, fs::path file, plare::index resumed_from)
      : every_(o.eval_every), episodes_(o.eval_episodes), seed_(o.seed), file_(std::move(file)) {
    // no evaluation with --eval-episodes 0, or on a task this program cannot run (a dataset
    // from elsewhere): training goes on, the summary has no curve
    if (every_ <= 0 || episodes_ <= 0 || !plare_cli::tasks().contains(task)) {
      every_ = 0;
      return;
    }
    env_ = std::make_unique<plare::any_environment>(plare_cli::tasks().find(task).make_environment({}));
    fs::create_directories(file_.parent_path());
    std::vector<std::string> kept;
    if (resumed_from > 0 && fs::exists(file_)) {
      std::ifstream in(file_);
      for (std::string line; std::getline(in, line);)
        if (!line.empty() && nlohmann::json::parse(line).at("step").get<plare::index>() <= resumed_from) kept.push_back(line);
    }
    std::ofstream out(file_, std::ios::trunc);
    for (const auto& l : kept) out << l << '\n';
    if (!out) throw plare::format_error(file_.string(), "", "cannot write");
  }

  template <class Trainer>
  void on_begin(Trainer& t) {
    if (every_ > 0 && t.step() == 0) record(t, 0);
  }
  template <class Trainer>
  void on_step(Trainer& t, const plare::step_stats& st) {
    if (every_ > 0 && (st.step + 1) % every_ == 0) record(t, st.step + 1);
  }

 private:
  template <class Trainer>
  void record(Trainer& t, plare::index step) {
    const std::uint64_t seed = plare::evaluation_seed(seed_, static_cast<std::uint64_t>(step));
    const auto r = plare::evaluate_policy(t.policy(), *env_, episodes_, seed);
    std::ofstream out(file_, std::ios::app);
    out << nlohmann::json{{"step", step}, {"episodes", episodes_}, {"seed", seed}, {"success_rate", r.success_rate},
                          {"mean_return", r.mean_return}}.dump()
        << '\n';
    if (!out) throw plare::format_error(file_.string(), "", "cannot append an evaluation");
  }

  plare::index every_, episodes_;
  std::uint64_t seed_;
  fs::path file_;
  std::unique_ptr<plare::any_environment> env_;
};

plare_cli::summary run(const train_options& o) {
  const auto ds = plare::io::load_dataset<float>(o.dataset);
  plare::train_config c;
  c.algo = o.algo == "bc" ? plare::algorithm::bc : plare::algorithm::cpl;
  c.hidden = parse_sizes(o.hidden, "--hidden");
  c.dropout = o.dropout ? *o.dropout : plare::paper::dropout(ds.task);
  c.cpl = {.alpha = o.alpha, .contrastive_bias = o.bias, .discount = o.discount};
  c.bc_coeff = o.bc_coeff;
  c.bc_on = o.bc_data == "pos" ? plare::bc_data::preferred : plare::bc_data::all;
  c.bc_steps = o.bc_steps;
  c.steps = o.steps;
  c.batch = o.batch;
  c.lr = o.lr;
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
    schedule = {{"scaled", true}, {"bc_steps", c.bc_steps}, {"warmup", c.warmup_steps}, {"steps", c.steps}};
    plare_cli::say("schedule scaled to " + std::to_string(c.steps) + " steps: " + std::to_string(c.bc_steps) +
                   " BC steps, " + std::to_string(c.warmup_steps) + " warm-up steps (PLARE: 200000 and 10000 of 500000)");
  }
  try {
    c.validate();
  } catch (const plare::usage_error& e) {  // name the command-line flag
    std::string flag = "--" + e.option();
    for (auto& ch : flag)
      if (ch == '_') ch = '-';
    if (flag == "--warmup-steps") flag = "--warmup";
    std::string what(e.message());
    const std::string prefix = "invalid " + e.option() + ": ";
    if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
    if (flag == "--warmup") what += " (--scale-schedule does this)";
    throw plare::usage_error(flag, what);
  }

  const auto prefs = plare::io::load_preferences(o.labels);
  prefs.validate_against(ds);
  const auto pairs = filtered_pairs(prefs, o.filter);
  if (pairs.empty()) throw plare::config_error("--filter", o.filter + " leaves no training pairs in " + o.labels);
  if (c.batch > static_cast<plare::index>(pairs.size()))
    throw plare::config_error("--batch", std::to_string(c.batch) + " pairs per batch is more than the " +
                                             std::to_string(pairs.size()) + " training pairs in " + o.labels +
                                             " (after --filter " + o.filter + ")");

  const fs::path ckpt = fs::path(o.out) / "checkpoint";
  bool resumed = false;
  plare::index resumed_from = 0;
  if (fs::exists(ckpt / "manifest.json")) {
    const auto stored = plare::read_checkpoint_config(ckpt);
    if (resumable_part(stored) != resumable_part(c))
      throw plare::config_error("--out", o.out + " holds a checkpoint of another configuration (" +
                                             resumable_part(stored).dump() + "); use another --out directory");
    resumed = true;
  }
  plare::trainer<float> t(c, ds, pairs);
  const nlohmann::json extra = {{"dataset", o.dataset}, {"labels", o.labels}, {"filter", o.filter}, {"task", ds.task}};
  if (resumed) {
    plare::load_checkpoint(ckpt, t);
    resumed_from = t.step();
    plare_cli::say("resuming " + o.out + " at step " + std::to_string(resumed_from) + " of " + std::to_string(c.steps));
  }

  plare_cli::progress bar("train " + o.algo, static_cast<long long>(c.steps));
  plare::step_stats last;
  double loss_avg = 0, acc_avg = 0;
  struct progress_cb {
    plare_cli::progress* bar;
    plare::step_stats* last;
    double *loss, *acc;
    void on_step(const plare::step_stats& s) {
      *last = s;
      // exponential averages: a readable bar, not one batch's noise
      *loss = s.step == 0 ? s.loss : 0.98 * *loss + 0.02 * s.loss;
      *acc = s.step == 0 ? s.accuracy : 0.98 * *acc + 0.02 * s.accuracy;
      char text[96];
      std::snprintf(text, sizeof text, "%s loss %.4f acc %.3f", s.bc_phase ? "bc " : "cpl", *loss, *acc);
      bar->update(static_cast<long long>(s.step) + 1, text);
    }
  } cb{&bar, &last, &loss_avg, &acc_avg};
  plare::checkpoint_every<float> saver(o.checkpoint_every, ckpt, extra);
  evaluation_log evals(o, ds.task, fs::path(o.out) / "evaluations.jsonl", resumed_from);
  double eval_secs = 0, save_secs = 0;
  timed<plare::checkpoint_every<float>> timed_saver{saver, save_secs};
  timed<evaluation_log> timed_evals{evals, eval_secs};
  const auto start = std::chrono::steady_clock::now();
  const plare::index ran = t.run(cb, timed_saver, timed_evals);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double train_secs = std::max(0.0, secs - eval_secs - save_secs);
  bar.finish();
  if (ran == 0 && !fs::exists(ckpt / "manifest.json")) plare::save_checkpoint(ckpt, t, extra);

  nlohmann::json s = {{"command", "train"},
                      {"out", o.out},
                      {"checkpoint", ckpt.string()},
                      {"algo", o.algo},
                      {"filter", o.filter},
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
                      {"config", plare::config_to_json(c)}};
  if (ran > 0) {
    s["final_loss"] = last.loss;
    s["final_accuracy"] = last.accuracy;
    s["loss_average"] = loss_avg;
    s["accuracy_average"] = acc_avg;
  }
  plare_cli::say("trained " + o.algo + " for " + std::to_string(ran) + " steps (" + std::to_string(t.step()) + " total) on " +
                 std::to_string(t.pair_count()) + " pairs in " + std::to_string(secs).substr(0, 6) + " s; checkpoint " +
                 ckpt.string());
  if (o.eval_episodes > 0 && plare_cli::tasks().contains(ds.task)) {
    const auto& task = plare_cli::tasks().find(ds.task);
    auto env = task.make_environment({});
    // the point after the last step: the same states as an evaluation point there would use
    const std::uint64_t seed = plare::evaluation_seed(o.seed, static_cast<std::uint64_t>(t.step()));
    const auto r = plare::evaluate_policy(t.policy(), env, o.eval_episodes, seed);
    plare_cli::say("success rate on " + ds.task + ": " + std::to_string(100.0 * r.success_rate).substr(0, 5) + "% over " +
                   std::to_string(o.eval_episodes) + " episodes");
    s["eval"] = {{"task", ds.task}, {"episodes", o.eval_episodes}, {"seed", seed}, {"success_rate", r.success_rate},
                 {"mean_return", r.mean_return}};
  }
  return s;
}

plare_cli::registrar reg{
    {"train", "train a policy with CPL or BC on a dataset and its preference labels", [](CLI::App& app) {
       auto o = std::make_shared<train_options>();
       app.add_option("--dataset", o->dataset, "trajectory dataset directory")->required();
       app.add_option("--labels", o->labels, "preference dataset directory (plare label)")->required();
       app.add_option("--algo", o->algo, "cpl or bc")->required()->check(CLI::IsMember({"cpl", "bc"}));
       app.add_option("--filter", o->filter, "equal labels: soft-equal (CPL, y = 0.5), ignore-equal (PLARE, weight 0), drop-equal")
           ->check(CLI::IsMember({"ignore-equal", "drop-equal", "soft-equal"}))
           ->capture_default_str();
       app.add_option("--hidden", o->hidden, "hidden layer sizes")->capture_default_str();
       app.add_option("--dropout", o->dropout,
                      "dropout probability in [0, 1) (default: PLARE's for the dataset's task: 0.4 drawer-open and "
                      "plate-slide, 0.25 otherwise)");
       app.add_option("--alpha", o->alpha, "CPL temperature alpha")->capture_default_str();
       app.add_option("--bias", o->bias, "CPL contrastive bias lambda in (0, 1]")->capture_default_str();
       app.add_option("--discount", o->discount, "per-step discount gamma in (0, 1] (CPL: 1)")->capture_default_str();
       app.add_option("--bc-coeff", o->bc_coeff, "weight of BC in the CPL phase (CPL-BC)")->capture_default_str();
       app.add_option("--bc-data", o->bc_data, "BC on all segments or the preferred ones (pos)")
           ->check(CLI::IsMember({"all", "pos"}))
           ->capture_default_str();
       app.add_option_function<long long>(
              "--bc-steps", [o](long long v) { o->bc_steps = v, o->bc_steps_given = true; },
              "BC-only steps before CPL (0: no BC phase and, as in CPL, no learning-rate warm-up)")
           ->default_str(std::to_string(o->bc_steps));
       app.add_option("--steps", o->steps, "total number of updates (BC phase included)")->capture_default_str();
       app.add_flag("--scale-schedule", o->scale_schedule,
                    "scale the BC phase and the warm-up to PLARE's proportions of --steps (40% and 2%); "
                    "an explicit --bc-steps or --warmup is kept");
       app.add_option("--batch", o->batch, "pairs per batch")->capture_default_str();
       app.add_option("--lr", o->lr, "Adam learning rate")->capture_default_str();
       app.add_option("--weight-decay", o->weight_decay, "Adam L2 weight decay")->capture_default_str();
       app.add_option_function<long long>(
              "--warmup", [o](long long v) { o->warmup = v, o->warmup_given = true; },
              "linear learning-rate warm-up steps after the BC phase (must end within --steps)")
           ->default_str(std::to_string(o->warmup));
       app.add_option("--checkpoint-every", o->checkpoint_every, "steps between checkpoints")->capture_default_str();
       app.add_option("--eval-every", o->eval_every,
                      "evaluate at step 0 and every K updates into OUT/evaluations.jsonl (plare report reads it; "
                      "0: only after training); each point draws fresh start states from the seed and its step")
           ->check(CLI::NonNegativeNumber)
           ->capture_default_str();
       app.add_option("--eval-episodes", o->eval_episodes,
                      "episodes per evaluation point, and after training (0: no evaluation)")->capture_default_str();
       app.add_option("--seed", o->seed, "random seed")->capture_default_str();
       app.add_option("--out", o->out, "output directory (its checkpoint/ is resumed when present)")->required();
       return [o] { return run(*o); };
     }}};

}  // namespace

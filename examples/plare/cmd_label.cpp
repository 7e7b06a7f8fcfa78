// SPDX-License-Identifier: MIT
// `plare label`: sample segment pairs and label them with a teacher, through a crash-safe label
// store: resumed by default, many requests in flight, failures kept and retried on request.
#include <csignal>
#include <plare/io/dataset_io.hpp>
#include <plare/label/run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <plare/select/frames.hpp>
#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>

#include "cli.hpp"
#include "tasks.hpp"
#include "teachers.hpp"

namespace {

struct label_options {
  std::string dataset;
  long long pairs = 0;
  long long segment_length = 64;
  std::string layout = "uniform";
  std::uint64_t seed = 0;
  std::string out;
  std::string store;  ///< default: OUT.labels
  long long max_in_flight = 8;
  long long max_failures_in_a_row = 50;
  bool retry_failed = false;
  bool no_sync = false;
  std::string frames = "plare";
  double simulate_latency = 0;   ///< > 0: answer through a slow teacher (a stand-in remote VLM)
  double simulate_failures = 0;
  plare_cli::teacher_options teacher;
};

/// A frame selector picked by name at run time.
struct named_frames {
  using frame_selector_concept = plare::frame_selector_tag;
  std::string label;
  std::function<std::vector<plare::index>(plare::index)> f;
  std::string name() const { return label; }
  std::vector<plare::index> select(plare::index L) const { return f(L); }
};

named_frames make_frames(const std::string& which) {
  if (which == "plare") {
    auto s = plare::plare_frames();
    return {s.name(), [s](plare::index L) { return s.select(L); }};
  }
  if (which == "first-middle-last") {
    plare::first_middle_last s;
    return {s.name(), [s](plare::index L) { return s.select(L); }};
  }
  plare::all_frames s;
  return {s.name(), [s](plare::index L) { return s.select(L); }};
}

template <class T>
plare::label_run_result label_with(const plare::trajectory_dataset<double>& ds, const plare::uniform_pair_sampler* uniform,
                                   const plare::fixed_pair_sampler* fixed, const named_frames& frames, T& teacher,
                                   const plare::label_run_options& opt, const plare::label_run_callbacks& cb) {
  if (uniform) return plare::run_labelling(ds, *uniform, frames, teacher, opt, cb);
  return plare::run_labelling(ds, *fixed, frames, teacher, opt, cb);
}

volatile std::sig_atomic_t interrupted = 0;
extern "C" void on_sigint(int) {
  interrupted = 1;
  std::signal(SIGINT, SIG_DFL);
}

std::string pct(double x) { return std::to_string(100.0 * x).substr(0, 5) + "%"; }

plare_cli::summary run(const label_options& o) {
  const auto ds = plare::io::load_dataset<double>(o.dataset);
  // uniform: pair k from stream k of the seed (any pair alone, so resuming needs no replay);
  // cpl: CPL's fixed layout, segment i against i + N, drawn once from the seed
  std::optional<plare::uniform_pair_sampler> uniform;
  std::optional<plare::fixed_pair_sampler> fixed;
  if (o.layout == "cpl") {
    plare::rng g(o.seed);
    fixed.emplace(plare::fixed_pair_sampler{plare::sample_cpl_pairs(ds, o.pairs, o.segment_length, g)});
  } else {
    uniform.emplace(plare::uniform_pair_sampler{o.segment_length, o.seed});
    uniform->pair(ds, 0);  // fails now, with the dataset's message, if segments do not fit
  }
  const auto frames = make_frames(o.frames);
  frames.select(o.segment_length);

  nlohmann::json teacher_settings = nlohmann::json::object();
  auto teacher = plare_cli::make_teacher(o.teacher, ds, o.segment_length, o.seed, plare_cli::tasks(), teacher_settings);

  plare::label_run_options opt;
  opt.store = o.store.empty() ? o.out + ".labels" : o.store;
  opt.pairs = o.pairs;
  opt.seed = o.seed;
  opt.max_in_flight = o.max_in_flight;
  opt.retry_failed = o.retry_failed;
  opt.max_failures_in_a_row = o.max_failures_in_a_row;
  opt.store_durability = o.no_sync ? plare::durability::process_crash : plare::durability::sync;
  opt.dataset_path = o.dataset;
  opt.extra_settings = {{"teacher_options", teacher_settings}, {"layout", o.layout}};

  std::unique_ptr<plare_cli::progress> bar;
  plare::label_run_callbacks cb;
  // Ctrl-C: stop asking, record what is in flight (already paid for), then exit; a second
  // Ctrl-C kills at once (the store is crash-safe either way)
  interrupted = 0;
  std::signal(SIGINT, on_sigint);
  cb.on_progress = [&](const plare::label_run_progress& p) {
    if (interrupted)
      throw plare::error("plare: interrupted; every answer so far is in " + opt.store.string() +
                         ", rerun the same command to continue");
    if (!bar) bar = std::make_unique<plare_cli::progress>("label", std::max<long long>(p.to_ask, 1));
    bar->update(p.asked, "labelled " + std::to_string(p.labelled) + "/" + std::to_string(p.total) + " failed " +
                             std::to_string(p.failed) + " retried " + std::to_string(p.retried));
  };

  plare::label_run_result res;
  const auto* u = uniform ? &*uniform : nullptr;
  const auto* f = fixed ? &*fixed : nullptr;
  if (o.simulate_latency > 0 || o.simulate_failures > 0) {
    plare::slow_teacher_options so;
    so.delay_seconds = o.simulate_latency;
    so.failure_rate = o.simulate_failures;
    plare::slow_teacher<plare::any_teacher<plare_cli::segment>> slow(so, std::move(teacher));
    res = label_with(ds, u, f, frames, slow, opt, cb);
  } else {
    res = label_with(ds, u, f, frames, teacher, opt, cb);
  }
  std::signal(SIGINT, SIG_DFL);
  if (bar) bar->finish();
  const auto& s = res.summary;

  plare::io::save_preferences(o.out, res.preferences);

  const auto c = res.preferences.counts();
  plare::agreement agree;
  const bool truth = ds.has_rewards();
  if (truth)
    for (const auto& r : res.preferences.records) {
      const double ra = plare::partial_return{}(plare_cli::segment(ds, r.pair.first));
      const double rb = plare::partial_return{}(plare_cli::segment(ds, r.pair.second));
      agree.add(r.value, plare::oracle_teacher<plare::partial_return>::compare(ra, rb, 0.0));
    }
  const std::string teacher_name = res.latest.empty() || !res.latest.front() ? std::string() : res.latest.front()->teacher;
  if (s.resumed_labels + s.resumed_failures > 0)
    plare_cli::say("resumed " + opt.store.string() + ": " + std::to_string(s.resumed_labels) + " labels, " +
                   std::to_string(s.resumed_failures) + " failures already there" +
                   (s.truncated_bytes ? ", torn tail of " + std::to_string(s.truncated_bytes) + " bytes removed" : ""));
  plare_cli::say("asked " + std::to_string(s.asked) + " (" + s.mode + ", " + std::to_string(s.seconds).substr(0, 5) +
                 " s): " + std::to_string(s.new_labels) + " labels, " + std::to_string(s.new_failures) + " failures, " +
                 std::to_string(s.retried) + " retries of which " + std::to_string(s.retried_ok) + " answered");
  plare_cli::say("labelled " + std::to_string(c.total()) + "/" + std::to_string(s.pairs) + " pairs: first " +
                 std::to_string(c.first) + ", second " + std::to_string(c.second) + ", equal " + std::to_string(c.equal) +
                 " (" + pct(c.equal_rate()) + "), failures " + std::to_string(s.failed) +
                 (s.failed ? " (kept in the store; rerun with --retry-failed to ask them again)" : ""));
  if (truth) plare_cli::say("agreement with the true returns: " + pct(agree.accuracy()) + " of non-equal labels");
  plare_cli::say("wrote " + o.out + " (store " + opt.store.string() + ")");

  nlohmann::json j = {{"command", "label"},
                      {"out", o.out},
                      {"store", opt.store.string()},
                      {"teacher", teacher_name},
                      {"pairs", s.pairs},
                      {"labels", c.total()},
                      {"first", c.first},
                      {"second", c.second},
                      {"equal", c.equal},
                      {"equal_rate", c.equal_rate()},
                      {"failures", s.failed},
                      {"unasked", s.unasked},
                      {"asked", s.asked},
                      {"new_labels", s.new_labels},
                      {"new_failures", s.new_failures},
                      {"retried", s.retried},
                      {"retried_ok", s.retried_ok},
                      {"resumed_labels", s.resumed_labels},
                      {"resumed_failures", s.resumed_failures},
                      {"truncated_bytes", s.truncated_bytes},
                      {"mode", s.mode},
                      {"seconds", s.seconds}};
  if (truth) j["agreement_with_return"] = agree.accuracy();
  if (o.teacher.score_stats) {
    j["score_cost"] = o.teacher.score_stats();
    plare_cli::say("score " + o.teacher.score + ": " + j["score_cost"].dump());
  }
  return j;
}

plare_cli::registrar reg{{"label", "label segment pairs with a teacher (resumable, concurrent, crash-safe)", [](CLI::App& app) {
                            auto o = std::make_shared<label_options>();
                            app.add_option("--dataset", o->dataset, "trajectory dataset directory")->required();
                            app.add_option("--pairs", o->pairs, "number of pairs to label")->required()->check(CLI::PositiveNumber);
                            app.add_option("--segment-length", o->segment_length, "steps per segment (PLARE: 64)")
                                ->check(CLI::PositiveNumber);
                            app.add_option("--layout", o->layout, "uniform random pairs, or cpl (segment i vs i + N)")
                                ->check(CLI::IsMember({"uniform", "cpl"}));
                            app.add_option("--seed", o->seed, "random seed")->required();
                            app.add_option("--out", o->out, "output preference dataset directory")->required();
                            app.add_option("--store", o->store,
                                           "label store (default OUT.labels); an existing one is resumed, and refused if "
                                           "made with other settings");
                            app.add_option("--max-in-flight", o->max_in_flight,
                                           "requests outstanding at once (thread-safe or asynchronous teachers)")
                                ->check(CLI::PositiveNumber);
                            app.add_option("--max-failures-in-a-row", o->max_failures_in_a_row,
                                           "stop after this many failed requests in a row (0: never)")
                                ->check(CLI::NonNegativeNumber);
                            app.add_flag("--retry-failed", o->retry_failed, "ask again the pairs whose last answer was a failure");
                            app.add_flag("--no-sync", o->no_sync,
                                         "do not fdatasync the store (survives a killed process, not a power cut)");
                            app.add_option("--frames", o->frames, "frames a VLM is shown, recorded with the labels")
                                ->check(CLI::IsMember({"plare", "first-middle-last", "all"}));
                            app.add_option("--simulate-latency", o->simulate_latency,
                                           "answer after this many seconds, like a remote VLM (testing)")
                                ->check(CLI::NonNegativeNumber);
                            app.add_option("--simulate-failures", o->simulate_failures,
                                           "fail this share of requests like an overloaded VLM (testing)")
                                ->check(CLI::Range(0.0, 1.0));
                            plare_cli::add_teacher_options(app, o->teacher);
                            return [o] { return run(*o); };
                          }}};
}  // namespace

// SPDX-License-Identifier: MIT
// `plare label`: sample segment pairs and label them with a teacher, through a crash-safe label
// store: resumed by default, many requests in flight, failures kept and retried on request.
#include <csignal>
#include <fstream>
#include <optional>
#include <plare/io/dataset_io.hpp>
#include <plare/io/label_run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <plare/teacher/noisy.hpp>
#include <plare/teacher/oracle.hpp>

#include "cli.hpp"
#include "guards.hpp"
#include "components.hpp"
#include "datasets.hpp"
#include "gemini.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::label_cmd {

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
  double simulate_latency = 0;  ///< > 0: answer through a slow teacher (a stand-in remote VLM)
  double simulate_failures = 0;
  std::string teacher = "oracle";
  plare_cli::registry_options teacher_options;  ///< every registered teacher's typed options
  plare_cli::registry_options frame_options;    ///< every registered frame selector's
  bool force = false;
  plare_cli::gemini_cli_options gemini;  ///< --teacher gemini (a VLM: frames, HTTP)
};

volatile std::sig_atomic_t interrupted = 0;
extern "C" void on_sigint(int) {
  interrupted = 1;
  std::signal(SIGINT, SIG_DFL);
}

std::string pct(double x) { return std::to_string(100.0 * x).substr(0, 5) + "%"; }

#ifdef PLARE_CLI_HAS_GEMINI
/// `--dry-run N`: renders the first N pairs and builds their requests exactly as they would be
/// sent (images dumped with --dump-images), prints sizes and a cost estimate, sends nothing.
template <class Sampler, class Frames, class Setup>
plare_cli::summary gemini_dry_run(const label_options& o,
                                  const plare::trajectory_dataset<double>& ds,
                                  const Sampler& sampler, const Frames& frames, Setup& g) {
  const auto n = std::min<long long>(o.gemini.dry_run, o.pairs);
  auto worker = g.renderer->make_worker();
  std::size_t bytes = 0;
  long long images = 0;
  for (long long k = 0; k < n; ++k) {
    const auto p = sampler.pair(ds, k);
    auto one = [&](const plare::segment_ref& r) {
      plare::segment_view<double> v(ds, r);
      auto steps = frames.select(v.length());
      auto imgs = worker(v, steps);
      plare::rendered_segment<double> s(v, std::move(steps), std::move(imgs));
      g.teacher->prepare(s);
      return s;
    };
    const auto a = one(p.first), b = one(p.second);
    const auto body = g.teacher->stage1_body(a, b).dump();
    bytes += body.size();
    images += static_cast<long long>(a.images.size() + b.images.size());
    if (!o.gemini.dump_images.empty()) {
      g.teacher->write_images(a, b);
      std::ofstream(o.gemini.dump_images + "/pair" + std::to_string(k) + "_stage1.json") << body;
      if (o.gemini.stages == 2)
        std::ofstream(o.gemini.dump_images + "/pair" + std::to_string(k) + "_stage2.json")
            << g.teacher->stage2_body("(the stage-1 analysis goes here)").dump(2);
    }
  }
  const double per_pair = g.teacher->estimated_pair_cost(images / std::max<long long>(n, 1));
  plare_cli::say("dry run: built " + std::to_string(n) + " stage-1 requests (" +
                 std::to_string(bytes / std::max<long long>(n, 1)) + " bytes each on average, " +
                 std::to_string(images) + " images), sent nothing");
  plare_cli::say("estimated cost: " + std::to_string(per_pair).substr(0, 8) + " USD a pair, " +
                 std::to_string(per_pair * static_cast<double>(o.pairs)).substr(0, 10) +
                 " USD for " + std::to_string(o.pairs) + " pairs (at " +
                 std::to_string(g.teacher->options().price_in) + "/" +
                 std::to_string(g.teacher->options().price_out) +
                 " USD per million input/output tokens)");
  return {{"command", "label"},
          {"dry_run", n},
          {"request_bytes", bytes},
          {"images", images},
          {"estimated_cost_per_pair_usd", per_pair},
          {"estimated_cost_usd", per_pair * static_cast<double>(o.pairs)}};
}
#endif

plare_cli::summary run(const label_options& o) {
  if (plare_cli::options().preflight) {  // plare run: the options checked, nothing written
    if (o.teacher != "gemini" && o.teacher != "openai")
      o.teacher_options.given(plare_cli::teachers(), o.teacher);
    plare_cli::make_from(plare_cli::frame_selectors(), o.frames,
                         o.frame_options.given(plare_cli::frame_selectors(), o.frames))
        .select(o.segment_length);
    return {};
  }
  // before any pair is asked (answers cost money): the output is new or a preference dataset
  // this command rewrites from its store, locked; the store path is writable and encodable
  const auto claimed = plare_cli::claim_output(o.out, "plare.preferences", true, o.force);
  plare_cli::require_writable_path(o.store.empty() ? o.out + ".labels" : o.store, "--store");
  plare_cli::require_memory(1024.0 * static_cast<double>(o.pairs), "--pairs",
                            std::to_string(o.pairs) + " pairs");
  const auto input = plare_cli::load_dataset_input<double>(o.dataset);  // a directory or a CPL .npz
  const auto& ds = input.ds;
  const plare::io::artifact_info& ds_info = input.info;
  // the options of the chosen parts, checked before any work
  const bool vlm = o.teacher == "gemini" || o.teacher == "openai";
  if (o.gemini.batch_api && o.teacher != "gemini")
    throw plare::usage_error("--batch-api",
                             "is Gemini's Batch API: it needs --teacher gemini, not " + o.teacher);
  if (o.gemini.batch_api && o.gemini.batch_poll_max < o.gemini.batch_poll)
    throw plare::usage_error("--batch-poll-max", "must be >= --batch-poll (" +
                                                     std::to_string(o.gemini.batch_poll) + ")");
  const auto teacher_given =
      vlm ? decltype(o.teacher_options.given(plare_cli::teachers(), o.teacher)){}
          : o.teacher_options.given(plare_cli::teachers(), o.teacher);
  const auto frames_given = o.frame_options.given(plare_cli::frame_selectors(), o.frames);
  const auto sampler = [&] {
    try {
      return plare_cli::make_from(
          plare_cli::pair_samplers(), o.layout, {},
          plare::pair_sampler_context<double>{ds, o.pairs, o.segment_length, o.seed});
    } catch (const plare::usage_error& e) {  // the library's option name -> the flag
      if (e.option() == "segment_length") throw plare::usage_error("--segment-length", e.reason());
      throw;
    }
  }();
  const auto frames = plare_cli::make_from(plare_cli::frame_selectors(), o.frames, frames_given);
  frames.select(o.segment_length);

  nlohmann::json teacher_settings = nlohmann::json::object();
#ifdef PLARE_CLI_HAS_GEMINI
  plare_cli::gemini_setup gemini;
  plare_cli::openai_setup openai;
  // f(teacher, renderer) on the VLM teacher chosen
  auto with_vlm = [&](auto&& f) {
    if (o.teacher == "openai") return f(*openai.teacher, *openai.renderer, openai);
    return f(*gemini.teacher, *gemini.renderer, gemini);
  };
  if (vlm) {
    plare_cli::refuse_unrenderable(ds, o.dataset,
                                   o.teacher);  // imported data: no states of plare's tasks
    if (ds.task.empty())
      throw plare::data_error(
          o.dataset + "/manifest.json", "task",
          "is empty: the " + o.teacher + " teacher needs the task to render it");
    if (o.teacher == "openai")
      openai = plare_cli::make_openai(o.gemini, plare_cli::tasks().find(ds.task), teacher_settings);
    else
      gemini = plare_cli::make_gemini(o.gemini, plare_cli::tasks().find(ds.task), teacher_settings);
    std::optional<plare_cli::summary> dry;
    with_vlm([&](auto& t, auto& r, auto& setup) {
      r.check(ds, o.dataset + "/states.npy");
      if (o.gemini.dry_run > 0)
        dry = gemini_dry_run(o, ds, sampler, frames, setup);
      else
        t.check_model();  // a retired model or a bad key fails before any pair
    });
    if (dry) return *dry;
  }
#else
  if (vlm) plare_cli::refuse_unrenderable(ds, o.dataset, o.teacher);
  if (vlm)
    throw plare::usage_error("--teacher",
                             o.teacher + " needs a build with plare::http and plare::image");
#endif
  using teacher_type = decltype(plare_cli::make_from(
      plare_cli::teachers(), o.teacher, teacher_given,
      plare::io::teacher_context{ds, o.segment_length, o.seed, plare_cli::tasks(),
                                 teacher_settings}));
  std::optional<teacher_type> teacher;
  if (!vlm)
    teacher.emplace(
        plare_cli::make_from(plare_cli::teachers(), o.teacher, teacher_given,
                             plare::io::teacher_context{ds, o.segment_length, o.seed,
                                                        plare_cli::tasks(), teacher_settings}));

  plare::io::label_run_options opt;
  opt.store = o.store.empty() ? o.out + ".labels" : o.store;
  opt.pairs = o.pairs;
  opt.seed = o.seed;
  opt.max_in_flight = o.max_in_flight;
  opt.retry_failed = o.retry_failed;
  opt.max_failures_in_a_row = o.max_failures_in_a_row;
  opt.store_durability =
      o.no_sync ? plare::io::durability::process_crash : plare::io::durability::sync;
  opt.dataset_path = o.dataset;
  opt.extra_settings = {{"teacher_options", teacher_settings}, {"layout", o.layout}};

  std::unique_ptr<plare_cli::progress> bar;
  plare::io::label_run_callbacks cb;
  // Ctrl-C: stop asking, record what is in flight (already paid for), then exit; a second
  // Ctrl-C kills at once (the store is crash-safe either way)
  interrupted = 0;
  std::signal(SIGINT, on_sigint);
  cb.on_progress = [&](const plare::io::label_run_progress& p) {
    if (interrupted)
      throw plare::error("interrupted; every answer so far is in " + opt.store.string() +
                         ", rerun the same command to continue");
    if (!bar)
      bar = std::make_unique<plare_cli::progress>("label", std::max<long long>(p.to_ask, 1));
    bar->update(p.asked, "labelled " + std::to_string(p.labelled) + "/" + std::to_string(p.total) +
                             " failed " + std::to_string(p.failed) + " retried " +
                             std::to_string(p.retried));
  };

  plare::io::label_run_result res;
#ifdef PLARE_CLI_HAS_GEMINI
  std::optional<plare::http::batch_run_result> batch;
#endif
  if (vlm) {
#ifdef PLARE_CLI_HAS_GEMINI
    if (o.gemini.batch_api) {
      plare::http::batch_options bo;
      bo.poll_initial_seconds = o.gemini.batch_poll;
      bo.poll_max_seconds = o.gemini.batch_poll_max;
      bo.on_event = [](const std::string& line) { plare_cli::say(line); };
      batch = plare::http::run_batch_labelling(ds, sampler, frames, *gemini.renderer,
                                               *gemini.teacher, opt, bo, cb);
      res = batch->run;
    } else {
      with_vlm([&](auto& t, auto& r, auto&) {
        res = plare::io::run_labelling(ds, sampler, frames, r, t, opt, cb);
      });
    }
#endif
  } else if (o.simulate_latency > 0 || o.simulate_failures > 0) {
    plare::slow_teacher_options so;
    so.delay_seconds = o.simulate_latency;
    so.failure_rate = o.simulate_failures;
    plare::slow_teacher<plare::any_teacher<plare::io::teacher_segment>> slow(so,
                                                                             std::move(*teacher));
    res = plare::io::run_labelling(ds, sampler, frames, slow, opt, cb);
  } else {
    res = plare::io::run_labelling(ds, sampler, frames, *teacher, opt, cb);
  }
  std::signal(SIGINT, SIG_DFL);
  if (bar) bar->finish();
  const auto& s = res.summary;

  plare::io::save_preferences(o.out, res.preferences,
                              {{"dataset", {{"path", o.dataset}, {"digest", ds_info.digest}}}});

  const auto c = res.preferences.counts();
  plare::agreement agree;
  const bool truth = ds.has_rewards();
  if (truth)
    for (const auto& r : res.preferences.records) {
      const double ra = plare::partial_return{}(plare::io::teacher_segment(ds, r.pair.first));
      const double rb = plare::partial_return{}(plare::io::teacher_segment(ds, r.pair.second));
      agree.add(r.value, plare::oracle_teacher<plare::partial_return>::compare(ra, rb, 0.0));
    }
  const std::string teacher_name =
      res.latest.empty() || !res.latest.front() ? std::string() : res.latest.front()->teacher;
  if (s.resumed_labels + s.resumed_failures > 0)
    plare_cli::say("resumed " + opt.store.string() + ": " + std::to_string(s.resumed_labels) +
                   " labels, " + std::to_string(s.resumed_failures) + " failures already there" +
                   (s.truncated_bytes
                        ? ", torn tail of " + std::to_string(s.truncated_bytes) + " bytes removed"
                        : ""));
  if (s.states_unchecked)
    plare_cli::say("note: " + opt.store.string() +
                   " was made before label stores fingerprinted the dataset's states; "
                   "it was resumed on the rest of the dataset's fingerprint (observations, "
                   "actions, rewards, episodes), "
                   "the states could not be compared. Label into a new --store to bind the answers "
                   "to the states too");
  plare_cli::say("asked " + std::to_string(s.asked) + " (" + s.mode + ", " +
                 std::to_string(s.seconds).substr(0, 5) + " s): " + std::to_string(s.new_labels) +
                 " labels, " + std::to_string(s.new_failures) + " failures, " +
                 std::to_string(s.retried) + " retries of which " + std::to_string(s.retried_ok) +
                 " answered");
  plare_cli::say(
      "labelled " + std::to_string(c.total()) + "/" + std::to_string(s.pairs) + " pairs: first " +
      std::to_string(c.first) + ", second " + std::to_string(c.second) + ", equal " +
      std::to_string(c.equal) + " (" + pct(c.equal_rate()) + "), failures " +
      std::to_string(s.failed) +
      (s.failed ? " (kept in the store; rerun with --retry-failed to ask them again)" : ""));
  if (truth)
    plare_cli::say("agreement with the true returns: " + pct(agree.accuracy()) +
                   " of non-equal labels");
  nlohmann::json vlm_usage;
#ifdef PLARE_CLI_HAS_GEMINI
  plare::http::both_orders_stats orders;
  if (vlm && o.gemini.both_orders) {
    for (const auto& r : res.latest)
      if (r) orders.add(r->result.raw);
    plare_cli::say("both orders: " + std::to_string(orders.pairs) +
                   " pairs asked in both orders, agreement " + pct(orders.agreement()) +
                   " (disagreements are equal labels); \"first\" answered in " +
                   pct(orders.first_share_ab()) + " of the pairs in order (a, b) and " +
                   pct(orders.first_share_ba()) + " in order (b, a)");
  }
  if (batch) {
    std::string jobs;
    for (const auto& jb : batch->jobs)
      if (jb.state != "filed")  // jobs of earlier, finished runs are not part of this one
        jobs += (jobs.empty() ? "" : ", ") + (jb.name.empty() ? jb.display_name : jb.name) +
                " (stage " + std::to_string(jb.stage) + ", " + std::to_string(jb.requests) +
                " requests, " + (jb.state.empty() ? std::string("open") : jb.state) +
                (jb.resumed ? ", resumed" : "") + ")";
    if (!batch->note.empty()) plare_cli::say("note: " + batch->note);
    plare_cli::say("Gemini Batch API: " + std::to_string(batch->creates) + " job(s) created, " +
                   std::to_string(batch->polls) +
                   " polls; jobs: " + (jobs.empty() ? std::string("none") : jobs) + "; " +
                   std::to_string(batch->prompt_tokens) + " input and " +
                   std::to_string(batch->output_tokens) + " output tokens, estimated cost " +
                   std::to_string(batch->cost).substr(0, 8) +
                   " USD at the batch price (half of --price-in/--price-out)");
    nlohmann::json jl = nlohmann::json::array();
    for (const auto& jb : batch->jobs)
      if (jb.state != "filed")
        jl.push_back({{"display_name", jb.display_name},
                      {"name", jb.name},
                      {"stage", jb.stage},
                      {"requests", jb.requests},
                      {"state", jb.state},
                      {"resumed", jb.resumed}});
    vlm_usage = {{"batch_api", true},
                 {"jobs_created", batch->creates},
                 {"polls", batch->polls},
                 {"jobs", jl},
                 {"input_tokens", batch->prompt_tokens},
                 {"output_tokens", batch->output_tokens},
                 {"estimated_cost_usd", batch->cost}};
  } else if (vlm) {
    const auto u2 = with_vlm([](auto& t, auto&, auto&) { return t.usage(); });
    plare_cli::say(
        std::string(o.teacher == "openai" ? "OpenAI-compatible server: " : "Gemini: ") +
        std::to_string(u2.requests) + " HTTP requests, " + std::to_string(u2.prompt_tokens) +
        " input and " + std::to_string(u2.output_tokens) + " output tokens, estimated cost " +
        std::to_string(u2.cost).substr(0, 8) + " USD at " +
        std::to_string(with_vlm([](auto& t, auto&, auto&) { return t.options().price_in; })) + "/" +
        std::to_string(with_vlm([](auto& t, auto&, auto&) { return t.options().price_out; })) +
        " USD per million tokens");
    vlm_usage = {{"requests", u2.requests},
                 {"input_tokens", u2.prompt_tokens},
                 {"output_tokens", u2.output_tokens},
                 {"estimated_cost_usd", u2.cost}};
    const std::string fallback =
        with_vlm([](auto& t, auto&, auto&) { return t.format_fallback(); });
    if (!fallback.empty()) {
      plare_cli::say("note: " + fallback);
      vlm_usage["response_format_fallback"] = fallback;
    }
    if (o.gemini.both_orders)
      vlm_usage["both_orders"] = {{"pairs", orders.pairs},
                                  {"agreement", orders.agreement()},
                                  {"first_share_ab", orders.first_share_ab()},
                                  {"first_share_ba", orders.first_share_ba()}};
  }
#endif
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
                      {"store_states_unchecked", s.states_unchecked},
                      {"mode", s.mode},
                      {"seconds", s.seconds}};
  if (truth) j["agreement_with_return"] = agree.accuracy();
  if (!vlm_usage.is_null()) j["vlm"] = vlm_usage;
  return j;
}

plare_cli::registrar reg{
    {"label", "label segment pairs with a teacher (resumable, concurrent, crash-safe)",
     [](CLI::App& app) {
       auto o = std::make_shared<label_options>();
       app.add_option("--dataset", o->dataset, "trajectory dataset directory")->required();
       app.add_option("--pairs", o->pairs, "number of pairs to label")
           ->required()
           ->check(CLI::PositiveNumber);
       app.add_option("--segment-length", o->segment_length, "steps per segment (PLARE: 64)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--layout", o->layout,
                      "pair sampler: " + plare_cli::describe_entries(plare_cli::pair_samplers()))
           ->check(CLI::IsMember(plare_cli::entry_names(plare_cli::pair_samplers())))
           ->capture_default_str();
       app.add_option("--seed", o->seed, "random seed")->required();
       app.add_option("--out", o->out, "output preference dataset directory")->required();
       app.add_option(
           "--store", o->store,
           "label store (default OUT.labels); an existing one is resumed, and refused if "
           "made with other settings");
       app.add_option("--max-in-flight", o->max_in_flight,
                      "requests outstanding at once (thread-safe or asynchronous teachers)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--max-failures-in-a-row", o->max_failures_in_a_row,
                      "stop after this many failed requests in a row (0: never)")
           ->check(CLI::NonNegativeNumber)
           ->capture_default_str();
       app.add_flag("--force", o->force,
                    "replace an --out that is not a preference dataset (the label store is kept)");
       app.add_flag("--retry-failed", o->retry_failed,
                    "ask again the pairs whose last answer was a failure");
       app.add_flag("--no-sync", o->no_sync,
                    "do not fdatasync the store (survives a killed process, not a power cut)");
       app.add_option("--frames", o->frames,
                      "frames a VLM is shown, recorded with the labels: " +
                          plare_cli::describe_entries(plare_cli::frame_selectors()))
           ->check(CLI::IsMember(plare_cli::entry_names(plare_cli::frame_selectors())))
           ->capture_default_str();
       app.add_option("--simulate-latency", o->simulate_latency,
                      "answer after this many seconds, like a remote VLM (testing)")
           ->check(CLI::NonNegativeNumber)
           ->capture_default_str();
       app.add_option("--simulate-failures", o->simulate_failures,
                      "fail this share of requests like an overloaded VLM (testing)")
           ->check(CLI::Range(0.0, 1.0))
           ->capture_default_str();
       auto teacher_names = plare_cli::entry_names(plare_cli::teachers());
       teacher_names.push_back("gemini");
       teacher_names.push_back("openai");
       app.add_option("--teacher", o->teacher,
                      plare_cli::describe_entries(plare_cli::teachers()) +
                          "; gemini: the Gemini API (a VLM shown rendered frames; paid); openai: "
                          "an OpenAI-compatible chat/completions "
                          "server (llama.cpp, vLLM, Ollama, Gemini's /v1beta/openai; tested "
                          "against a fake only)")
           ->check(CLI::IsMember(teacher_names))
           ->capture_default_str();
       plare_cli::add_gemini_options(app, o->gemini);
       // each registered part's typed options become options of this command
       o->teacher_options.declare(app, plare_cli::teachers(), "--teacher");
       o->frame_options.declare(app, plare_cli::frame_selectors(), "--frames");
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::label_cmd

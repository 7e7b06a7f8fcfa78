// SPDX-License-Identifier: MIT
// Gemini's Batch API path (`run_batch_labelling`, http/batch.hpp) over loopback against the
// fake's batch endpoints (create, poll with PENDING/RUNNING/end state, list), real label store
// files: the same labels as the online path for the same rule, one job per stage, nothing
// created again on a rerun; per-item errors failing only their pair; failed and expired jobs
// filing failures that --retry-failed submits again; a create whose answer was lost found by
// its display name (no second job); a submit that never reached the API submitted again;
// and the store rules (online runs refuse open jobs; old stores resume).
#include <doctest/doctest.h>

#include <unistd.h>

#include <plare/core/dataset.hpp>
#include <plare/http/batch.hpp>
#include <plare/io/label_run.hpp>
#include <plare/select/frames.hpp>

#include "fake_gemini.hpp"
#include "shade_fixture.hpp"

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace gemini_batch_test {
namespace {

using namespace plare::http;
using plare_test::fake_gemini;

struct fixture {
  fake_gemini server;
  plare::trajectory_dataset<double> ds = plare_test::shade_dataset(20, 100, 7);
  const plare::uniform_pair_sampler sampler{64, 3};
  fixture() {
    server.composite = true;
    server.frame_width = server.frame_height = 32;
    server.rule = plare_test::brighter;
    server.batch_pending_seconds = 0.03;
    server.batch_running_seconds = 0.1;
    server.start();
  }
  gemini_options options() const {
    gemini_options o;
    o.base_url = server.base_url();
    o.model = "gemini-test-flash";
    o.api_key = server.key;
    o.prompts = load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
    o.price_in = 0.3;
    o.price_out = 2.5;
    o.http.total_timeout_ms = 5000;
    o.http.connect_timeout_ms = 5000;
    o.http.max_host_connections = 4;
    o.http.time = std::make_shared<fast_clock>(100);
    return o;
  }
  static batch_options fast() {
    batch_options b;
    b.poll_initial_seconds = 0.02;
    b.poll_max_seconds = 0.1;
    return b;
  }
  plare::io::label_run_options run_options(const std::string& dir, plare::index pairs,
                                           const gemini_teacher& t) const {
    plare::io::label_run_options opt;
    opt.store = dir + "/labels.store";
    opt.pairs = pairs;
    opt.seed = 5;
    opt.max_in_flight = 8;
    opt.extra_settings = t.settings();
    return opt;
  }
  batch_run_result batch(gemini_teacher& t, const plare::io::label_run_options& opt,
                         batch_options b = fast()) {
    return run_batch_labelling(ds, sampler, plare::plare_frames(), plare_test::shade_renderer{}, t,
                               opt, b);
  }
  /// What the rule says for pair k, as the store writes it.
  std::string expected(plare::index k) const {
    const auto p = sampler.pair(ds, k);
    const double a = ds.observations()(0, ds.episode(p.first.episode).begin + p.first.start + 63);
    const double b = ds.observations()(0, ds.episode(p.second.episode).begin + p.second.start + 63);
    const auto want =
        plare_test::brighter({plare_test::shade_frame(static_cast<int>(20 + 200 * a), 63)},
                             {plare_test::shade_frame(static_cast<int>(20 + 200 * b), 63)});
    return want == "first" ? "first" : want == "second" ? "second" : "equal";
  }
  std::string dir(const std::string& name) const {
    const auto d = std::string(PLARE_TEST_BINARY_DIR) + "/tmp_batch_" + name + "_" +
                   std::to_string(::getpid());
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
  }
};

std::string label_of(const plare::io::label_run_result& r, plare::index k) {
  const auto& rec = r.latest[static_cast<std::size_t>(k)];
  if (!rec) return "(none)";
  if (!rec->result.ok()) return "failure: " + rec->result.error;
  return std::string(plare::to_string(rec->result.value->value));
}

std::vector<std::string> entry_types(const std::string& store) {
  std::vector<std::string> t;
  for (const auto& e : plare::io::read_label_store(store).entries) t.push_back(e["type"]);
  return t;
}

}  // namespace

TEST_CASE("batch: parsing operations in the shapes the API answers") {
  const auto op = parse_batch_operation(
      R"({"name": "batches/abc123", "metadata": {"@type": "x", "displayName": "plare-1",
      "state": "BATCH_STATE_SUCCEEDED", "batchStats": {"requestCount": "2"}}, "done": true,
      "response": {"@type": "y", "inlinedResponses": {"inlinedResponses": [
        {"response": {"candidates": [{"content": {"parts": [{"text": "first"}]}}]}, "metadata": {"key": "pair-0-attempt-0"}},
        {"error": {"code": 13, "message": "Internal error encountered.", "status": "INTERNAL"}, "metadata": {"key": "pair-1-attempt-0"}}]}}})");
  CHECK(op.parsed);
  CHECK(op.name == "batches/abc123");
  CHECK(op.display_name == "plare-1");
  CHECK(op.done);
  CHECK(batch_state_short(op.state) == "SUCCEEDED");
  REQUIRE(op.items.size() == 2);
  CHECK(op.items[0].key == "pair-0-attempt-0");
  CHECK(op.items[0].has_response);
  CHECK(op.items[1].error == "INTERNAL (code 13): Internal error encountered.");
  // the SDK's state names, and a running job
  CHECK(batch_state_final("JOB_STATE_EXPIRED"));
  const auto running = parse_batch_operation(
      R"({"name": "batches/x", "metadata": {"state": "BATCH_STATE_RUNNING"}})");
  CHECK_FALSE(running.done);
  CHECK_FALSE(running.has_inline);
  const auto failed = parse_batch_operation(
      R"({"name": "batches/x", "done": true, "error": {"code": 13, "message": "boom"},
      "metadata": {"state": "BATCH_STATE_FAILED"}})");
  CHECK(failed.done);
  CHECK(failed.error == "(code 13): boom");
  CHECK_FALSE(parse_batch_operation("<html>").parsed);
  // ids go into URLs: only batches/<url-safe id>
  CHECK(valid_batch_name("batches/abc-1_2"));
  CHECK_FALSE(valid_batch_name("batches/../models"));
  CHECK_FALSE(valid_batch_name("batches/"));
  CHECK_FALSE(valid_batch_name("models/x"));
}

TEST_CASE(
    "batch: the same labels as the online path, one job per stage, nothing created again on a "
    "rerun") {
  fixture f;
  const auto dir = f.dir("happy");
  constexpr plare::index N = 24;
  // online, as the reference
  gemini_teacher online(f.options());
  auto oopt = f.run_options(dir + "/online", N, online);
  std::filesystem::create_directories(dir + "/online");
  const auto ref = plare::io::run_labelling(f.ds, f.sampler, plare::plare_frames(),
                                            plare_test::shade_renderer{}, online, oopt);
  REQUIRE(ref.summary.labelled == N);
  const auto online_requests = f.server.requests().size();

  gemini_teacher t(f.options());
  const auto opt = f.run_options(dir, N, t);
  std::vector<std::string> events;
  auto b = fixture::fast();
  b.on_event = [&](const std::string& e) { events.push_back(e); };
  const auto res = f.batch(t, opt, b);
  CHECK(res.run.summary.labelled == N);
  CHECK(res.run.summary.failed == 0);
  CHECK(res.creates == 2);
  CHECK(f.server.batch_creates() == 2);
  CHECK(f.server.requests().size() > online_requests);
  REQUIRE(res.jobs.size() == 2);
  CHECK(res.jobs[0].stage == 1);
  CHECK(res.jobs[1].stage == 2);
  CHECK(res.jobs[0].requests == static_cast<std::size_t>(N));
  CHECK(batch_state_short(res.jobs[1].state) == "SUCCEEDED");
  CHECK(res.polls >= 2);
  CHECK(res.prompt_tokens > 0);
  CHECK(res.cost > 0);
  for (plare::index k = 0; k < N; ++k) {
    CAPTURE(k);
    CHECK(label_of(res.run, k) == label_of(ref, k));
    CHECK(label_of(res.run, k) == f.expected(k));
    const auto& rec = *res.run.latest[static_cast<std::size_t>(k)];
    CHECK(rec.teacher == ref.latest[static_cast<std::size_t>(k)]->teacher);
    const auto raw = nlohmann::json::parse(rec.result.raw);
    CHECK(raw["analysis"].get<std::string>().find("VERDICT=") != std::string::npos);
    CHECK(raw["batch"]["stage1"] == res.jobs[0].name);
    CHECK(raw["batch"]["stage2"] == res.jobs[1].name);
    CHECK(rec.result.input_tokens > 0);
  }
  // the keys are the pairs' and attempts'
  const auto keys = f.server.batch_keys(0);
  REQUIRE(keys.size() == static_cast<std::size_t>(N));
  CHECK(keys[3] == "pair-3-attempt-0");
  CHECK(f.server.problems().empty());
  CHECK(!events.empty());
  // the store: the same settings as the online store; each job submitted, recorded, ended
  CHECK(plare::io::read_label_store(opt.store).settings ==
        plare::io::read_label_store(oopt.store).settings);
  const auto types = entry_types(opt.store.string());
  CHECK(std::count(types.begin(), types.end(), "batch_submit") == 2);
  CHECK(std::count(types.begin(), types.end(), "batch_job") == 2);
  CHECK(std::count(types.begin(), types.end(), "batch_end") == 2);
  CHECK(std::count(types.begin(), types.end(), "batch_analysis") == N);
  // a rerun creates nothing; the labels are the store's
  gemini_teacher again(f.options());
  const auto res2 = f.batch(again, opt);
  CHECK(res2.creates == 0);
  CHECK(f.server.batch_creates() == 2);
  CHECK(res2.run.summary.resumed_labels == N);
  // an online run on the batch store (no open job) asks only the new pairs
  gemini_teacher more(f.options());
  auto mopt = opt;
  mopt.pairs = N + 4;
  const auto res3 = plare::io::run_labelling(f.ds, f.sampler, plare::plare_frames(),
                                             plare_test::shade_renderer{}, more, mopt);
  CHECK(res3.summary.asked == 4);
  CHECK(res3.summary.labelled == N + 4);
  // and a batch run on an online store asks only what it lacks
  gemini_teacher on_online(f.options());
  auto popt = oopt;
  popt.pairs = N + 3;
  const auto res4 = f.batch(on_online, popt);
  CHECK(res4.creates == 2);
  CHECK(res4.run.summary.asked == 3);
  CHECK(res4.jobs.back().requests == 3);
  CHECK(res4.run.summary.labelled == N + 3);
  for (plare::index k = N; k < N + 3; ++k) CHECK(label_of(res4.run, k) == f.expected(k));
  std::filesystem::remove_all(dir);
}

TEST_CASE("batch: one stage; requests over the size limit go as several jobs") {
  fixture f;
  const auto dir = f.dir("single");
  auto o = f.options();
  o.stages = 1;
  gemini_teacher t(o);
  auto opt = f.run_options(dir, 12, t);
  auto b = fixture::fast();
  b.max_job_bytes = 20000;  // a few requests per job
  const auto res = f.batch(t, opt, b);
  CHECK(res.run.summary.labelled == 12);
  CHECK(res.creates >= 3);
  std::size_t covered = 0;
  for (const auto& jb : res.jobs) {
    CHECK(jb.stage == 1);
    covered += jb.requests;
  }
  CHECK(covered == 12);
  for (plare::index k = 0; k < 12; ++k) CHECK(label_of(res.run, k) == f.expected(k));
  CHECK(f.server.problems().empty());
  std::filesystem::remove_all(dir);
}

TEST_CASE("batch: per-item errors fail only their pair; --retry-failed submits them again") {
  fixture f;
  const auto dir = f.dir("items");
  f.server.batch_item_fault = [](const std::string& key, int job) -> std::string {
    if (job == 0 && key == "pair-3-attempt-0") return "error";
    if (job == 0 && key == "pair-5-attempt-0") return "blocked";
    if (job == 0 && key == "pair-9-attempt-0") return "missing";
    if (job == 1 && key == "pair-7-attempt-0") return "garbage";
    if (job == 1 && key == "pair-8-attempt-0") return "error";
    return "";
  };
  gemini_teacher t(f.options());
  auto opt = f.run_options(dir, 16, t);
  const auto res = f.batch(t, opt);
  CHECK(res.creates == 2);
  CHECK(res.run.summary.labelled == 11);
  CHECK(res.run.summary.failed == 5);
  CHECK(label_of(res.run, 3).find("stage 1 (analysis) failed in batch job") != std::string::npos);
  CHECK(label_of(res.run, 3).find("INTERNAL") != std::string::npos);
  CHECK(label_of(res.run, 5).find("blocked (SAFETY)") != std::string::npos);
  CHECK(label_of(res.run, 9).find("no answer for this request") != std::string::npos);
  CHECK(label_of(res.run, 7).find("stage 2 (label): unparseable answer") != std::string::npos);
  CHECK(label_of(res.run, 8).find("stage 2 (label) failed in batch job") != std::string::npos);
  // a failed pair's record keeps what there was (the analysis of stage 1)
  CHECK(nlohmann::json::parse(res.run.latest[7]->result.raw)["analysis"].get<std::string>().find(
            "VERDICT=") != std::string::npos);
  for (plare::index k : {0, 1, 2, 4, 6, 10, 11, 12, 13, 14, 15})
    CHECK(label_of(res.run, k) == f.expected(k));
  // the stage-2 job covered only the pairs whose analysis came back
  REQUIRE(res.jobs.size() == 2);
  CHECK(res.jobs[1].requests == 13);
  // a rerun without --retry-failed changes nothing; with it, the five are asked again
  gemini_teacher t2(f.options());
  const auto same = f.batch(t2, opt);
  CHECK(same.creates == 0);
  CHECK(same.run.summary.failed == 5);
  f.server.batch_item_fault = nullptr;
  opt.retry_failed = true;
  gemini_teacher t3(f.options());
  const auto fixed = f.batch(t3, opt);
  CHECK(fixed.creates == 2);
  CHECK(fixed.jobs.back().requests == 5);
  CHECK(fixed.run.summary.labelled == 16);
  CHECK(fixed.run.summary.retried == 5);
  CHECK(fixed.run.summary.retried_ok == 5);
  for (plare::index k = 0; k < 16; ++k) CHECK(label_of(fixed.run, k) == f.expected(k));
  CHECK(fixed.run.latest[3]->attempt == 1);
  CHECK(f.server.problems().empty());
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "batch: a job that expires or fails files a failure per pair, naming it; --retry-failed "
    "submits them anew") {
  fixture f;
  for (const std::string end : {"EXPIRED", "FAILED", "CANCELLED"}) {
    for (const int failing_stage : {1, 2}) {
      CAPTURE(end);
      CAPTURE(failing_stage);
      const int jobs_before = f.server.batch_creates();
      f.server.batch_outcome = [end, failing_stage, jobs_before](int i) {
        return i == jobs_before + failing_stage - 1 ? end : std::string("SUCCEEDED");
      };
      const auto dir = f.dir("end_" + end + std::to_string(failing_stage));
      gemini_teacher t(f.options());
      auto opt = f.run_options(dir, 10, t);
      const auto res = f.batch(t, opt);
      CHECK(res.creates == failing_stage);  // no stage 2 after a lost stage 1
      CHECK(res.run.summary.failed == 10);
      CHECK(res.run.summary.labelled == 0);
      const std::string why = label_of(res.run, 4);
      CHECK(why.find("ended BATCH_STATE_" + end) != std::string::npos);
      CHECK(why.find("--retry-failed") != std::string::npos);
      CHECK(why.find(failing_stage == 1 ? "stage 1" : "stage 2") != std::string::npos);
      if (end == "FAILED") CHECK(why.find("internal error") != std::string::npos);
      opt.retry_failed = true;
      gemini_teacher t2(f.options());
      const auto again = f.batch(t2, opt);
      CHECK(again.creates == 2);
      CHECK(again.run.summary.labelled == 10);
      for (plare::index k = 0; k < 10; ++k) CHECK(label_of(again.run, k) == f.expected(k));
      std::filesystem::remove_all(dir);
    }
  }
  CHECK(f.server.problems().empty());
}

TEST_CASE(
    "batch: a create whose answer was lost is found by its name, never created twice; an unsent "
    "one is sent again") {
  fixture f;
  const auto dir = f.dir("lost");
  std::filesystem::create_directories(dir + "/a");
  std::filesystem::create_directories(dir + "/b");
  // a lost answer, the run goes on: the job is looked up in the list and polled
  f.server.batch_drop_creates = 1;
  f.server.batch_page_size = 1;  // the list is read page by page
  {
    gemini_teacher t(f.options());
    const auto res = f.batch(t, f.run_options(dir + "/a", 8, t));
    CHECK(res.run.summary.labelled == 8);
    CHECK(f.server.batch_creates() == 2);  // one job per stage, the first found by its name
    for (plare::index k = 0; k < 8; ++k) CHECK(label_of(res.run, k) == f.expected(k));
  }
  // a run that stops there (no retries: as if killed before the id was recorded)
  f.server.reset_counts();
  const int before = f.server.batch_creates();
  f.server.batch_drop_creates = 1;
  auto o = f.options();
  o.http.retry.max_attempts = 1;
  gemini_teacher once(o);
  const auto opt = f.run_options(dir + "/b", 8, once);
  CHECK_THROWS_WITH_AS(f.batch(once, opt), doctest::Contains("recorded as submitted"),
                       plare::error);
  CHECK(f.server.batch_creates() == before + 1);
  // the store has the submit without an id: an online run refuses it, naming --batch-api
  {
    gemini_teacher online(f.options());
    CHECK_THROWS_WITH_AS(plare::io::run_labelling(f.ds, f.sampler, plare::plare_frames(),
                                                  plare_test::shade_renderer{}, online, opt),
                         doctest::Contains("--batch-api"), plare::usage_error);
  }
  // a rerun with fewer pairs than the open job covers could not file them: refused
  {
    gemini_teacher fewer(f.options());
    auto small = opt;
    small.pairs = 4;
    CHECK_THROWS_WITH_AS(f.batch(fewer, small), doctest::Contains("--pairs 8"), plare::usage_error);
  }
  // the rerun finds the job by its display name: only stage 2 is created
  gemini_teacher t(f.options());
  const auto res = f.batch(t, opt);
  CHECK(f.server.batch_creates() == before + 2);
  CHECK(res.creates == 1);
  CHECK(res.run.summary.labelled == 8);
  for (plare::index k = 0; k < 8; ++k) CHECK(label_of(res.run, k) == f.expected(k));
  // a submit that never reached the API (killed before the create): not in the list, so its
  // pairs are submitted again
  {
    plare::io::label_store s = plare::io::label_store::open(opt.store);
    s.append_entry({{"type", "batch_submit"},
                    {"display_name", "plare-never-sent-stage1"},
                    {"stage", 1},
                    {"items", {{8, 0}, {9, 0}}},
                    {"unix_ms", 1}});
  }
  auto more = opt;
  more.pairs = 10;
  gemini_teacher t2(f.options());
  std::vector<std::string> events;
  auto b = fixture::fast();
  b.on_event = [&](const std::string& e) { events.push_back(e); };
  const auto res2 = f.batch(t2, more, b);
  CHECK(res2.run.summary.labelled == 10);
  CHECK(res2.creates == 2);
  bool said = false;
  for (const auto& e : events) said |= e.find("never created") != std::string::npos;
  CHECK(said);
  for (plare::index k = 0; k < 10; ++k) CHECK(label_of(res2.run, k) == f.expected(k));
  CHECK(f.server.problems().empty());
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "batch: a run stopped while it files a job's answers: the rerun files the rest, creating "
    "nothing") {
  fixture f;
  const auto dir = f.dir("stopped");
  gemini_teacher t(f.options());
  const auto opt = f.run_options(dir, 12, t);
  plare::io::label_run_callbacks cb;
  int seen = 0;
  cb.on_record = [&](const plare::io::store_record&) {
    if (++seen == 5) throw std::runtime_error("stopped while filing");
  };
  CHECK_THROWS_WITH(run_batch_labelling(f.ds, f.sampler, plare::plare_frames(),
                                        plare_test::shade_renderer{}, t, opt, fixture::fast(), cb),
                    "stopped while filing");
  CHECK(f.server.batch_creates() == 2);
  const auto mid = plare::io::read_label_store(opt.store);
  CHECK(mid.records.size() == 12);  // durable before they were reported
  const auto open = plare::io::open_batch_jobs(mid);
  REQUIRE(open.size() == 1);  // stage 2 has no end yet
  gemini_teacher again(f.options());
  const auto res = f.batch(again, opt);
  CHECK(res.creates == 0);
  CHECK(f.server.batch_creates() == 2);
  CHECK(res.run.summary.asked == 0);
  CHECK(res.run.summary.labelled == 12);
  for (plare::index k = 0; k < 12; ++k) CHECK(label_of(res.run, k) == f.expected(k));
  CHECK(plare::io::open_batch_jobs(plare::io::read_label_store(opt.store)).empty());
  CHECK(plare::io::read_label_store(opt.store).records.size() == 12);  // nothing filed twice
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "batch: options it does not support are refused; a bad key stops before anything is "
    "submitted") {
  fixture f;
  const auto dir = f.dir("refused");
  auto o = f.options();
  o.both_orders = true;
  gemini_teacher both(o);
  CHECK_THROWS_WITH_AS(f.batch(both, f.run_options(dir, 4, both)),
                       doctest::Contains("--both-orders"), plare::usage_error);
  auto c = f.options();
  c.stage2 = stage2_mode::conversation;
  gemini_teacher conv(c);
  CHECK_THROWS_WITH_AS(f.batch(conv, f.run_options(dir, 4, conv)),
                       doctest::Contains("--stage2 conversation"), plare::usage_error);
  auto k = f.options();
  k.api_key = "wrong-key-5120";
  gemini_teacher bad(k);
  std::filesystem::create_directories(dir + "/bad");
  try {
    f.batch(bad, f.run_options(dir + "/bad", 4, bad));
    FAIL("no error");
  } catch (const plare::error& e) {
    INFO(std::string(e.what()));
    CHECK(std::string(e.what()).find("GEMINI_API_KEY") != std::string::npos);
    CHECK(std::string(e.what()).find("wrong-key-5120") == std::string::npos);
  }
  CHECK(f.server.batch_creates() == 0);
  std::filesystem::remove_all(dir);
}
}  // namespace gemini_batch_test

// SPDX-License-Identifier: MIT
// The HTTP client and the Gemini teacher over loopback against the fake API (fake_gemini.hpp):
// each fault the issue lists, retries, waits honoured on an accelerated clock, the shared
// throttle after a 429, the rpm cap, keys, models, rejected request shapes, and a labelling
// run through run_labelling with frames drawn from the data.
#include <doctest/doctest.h>

#include <unistd.h>

#include <fstream>
#include <future>
#include <plare/core/dataset.hpp>
#include <plare/http/gemini.hpp>
#include <plare/io/label_run.hpp>
#include <plare/select/frames.hpp>
#include <set>
#include <sstream>

#include "fake_gemini.hpp"
#include "shade_fixture.hpp"

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace gemini_fake_test {
namespace {

using namespace plare::http;
using plare_test::fake_gemini;
using plare_test::fault;

using plare_test::brighter;
using plare_test::mean;
using plare_test::shade_dataset;
using plare_test::shade_frame;
using plare_test::shade_renderer;

gemini_options teacher_options(const fake_gemini& f, double clock_factor = 100) {
  gemini_options o;
  o.base_url = f.base_url();
  o.model = "gemini-test-flash";
  o.api_key = f.key;
  o.prompts = load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.total_timeout_ms =
      static_cast<long>(1000 * plare_test::time_scale());  // the fake's slow answer takes 1.5 s
  o.http.connect_timeout_ms = 5000;
  o.http.max_host_connections = 4;
  o.http.time = std::make_shared<fast_clock>(clock_factor);
  return o;
}

struct fixture {
  fake_gemini server;
  plare::trajectory_dataset<double> ds = shade_dataset(20, 100, 7);
  fixture() {
    server.composite = true;
    server.frame_width = server.frame_height = 32;
    server.rule = brighter;
    server.start();
  }
  plare::rendered_segment<double> seg(int episode, int shade) {
    plare::segment_view<double> v(ds, {episode, 0, 64});
    return {v, {0, 36, 63}, {shade_frame(shade, 0), shade_frame(shade, 1), shade_frame(shade, 2)}};
  }
};

plare::teacher_result ask(gemini_teacher& t, const plare::rendered_segment<double>& a,
                          const plare::rendered_segment<double>& b) {
  plare::rng g(1);
  return t.label(a, b, g);
}

/// Sends `q` on `c` and waits for its completion (the client's callback API, synchronously).
response send_and_wait(client& c, const request& q) {
  std::promise<response> p;
  c.send(q, [&](response x) { p.set_value(std::move(x)); });
  return p.get_future().get();
}

}  // namespace

TEST_CASE("every retryable fault once, then the answer: the label the rule gives") {
  fixture f;
  for (const fault kind : plare_test::retryable_faults()) {
    CAPTURE(plare_test::fault_name(kind));
    f.server.reset_counts();
    f.server.faults = [kind](const std::string&, int arrival) {
      return arrival == 1 ? kind : fault::none;
    };
    gemini_teacher t(teacher_options(f.server));
    const auto r = ask(t, f.seg(0, 60), f.seg(1, 180));
    REQUIRE_MESSAGE(r.ok(), r.error);
    CHECK(*r.value == plare::label::second());
    CHECK(r.input_tokens > 0);
    CHECK(r.output_tokens > 0);
    const auto raw = nlohmann::json::parse(r.raw);
    CHECK(raw["analysis"].get<std::string>().find("VERDICT=second") != std::string::npos);
    CHECK(raw["answer"] == "second");
    // two stages, each faulted once: four requests
    const auto log = f.server.requests();
    CHECK(log.size() == 4);
    for (const auto& q : log) {
      CHECK(q.api_key_header == f.server.key);
      CHECK(q.query_key.empty());
    }
    CHECK(f.server.fault_counts().at(kind) == 2);
    CHECK(f.server.problems().empty());
  }
}

TEST_CASE("answers that are not labels are failures kept with their text, asked once") {
  fixture f;
  for (const fault kind :
       {fault::blocked, fault::max_tokens, fault::safety_finish, fault::malformed_200}) {
    CAPTURE(plare_test::fault_name(kind));
    f.server.reset_counts();
    f.server.faults = [kind](const std::string&, int) { return kind; };
    gemini_teacher t(teacher_options(f.server));
    const auto r = ask(t, f.seg(0, 60), f.seg(1, 180));
    CHECK_FALSE(r.ok());
    CHECK_FALSE(r.raw.empty());
    CHECK(f.server.requests().size() == 1);
    CHECK(t.stop_reason().empty());
    if (kind == fault::blocked) CHECK(r.error.find("blocked (SAFETY)") != std::string::npos);
    if (kind == fault::max_tokens) CHECK(r.error.find("MAX_TOKENS") != std::string::npos);
  }
  // the model says something else: unparseable, the text kept
  f.server.reset_counts();
  f.server.faults = nullptr;
  f.server.rule = [](const auto&, const auto&) { return std::string("the second one, probably"); };
  gemini_options o = teacher_options(f.server);
  o.stages = 1;
  gemini_teacher t(o);
  const auto r = ask(t, f.seg(0, 60), f.seg(1, 180));
  CHECK_FALSE(r.ok());
  CHECK(r.error.find("unparseable") != std::string::npos);
  CHECK(r.raw.find("the second one, probably") != std::string::npos);
}

TEST_CASE(
    "a daily quota and a bad key stop the run; neither is retried; the key is in no message") {
  fixture f;
  f.server.faults = [](const std::string&, int) { return fault::daily_quota; };
  {
    gemini_teacher t(teacher_options(f.server));
    const auto r = ask(t, f.seg(0, 60), f.seg(1, 180));
    CHECK_FALSE(r.ok());
    CHECK(f.server.requests().size() == 1);
    CHECK(t.stop_reason().find("daily quota") != std::string::npos);
    // after a stop nothing more is sent
    const auto again = ask(t, f.seg(2, 60), f.seg(3, 180));
    CHECK(again.error.find("not sent") != std::string::npos);
    CHECK(f.server.requests().size() == 1);
  }
  f.server.faults = nullptr;
  f.server.reset_counts();
  auto o = teacher_options(f.server);
  o.api_key = "wrong-key-5d2c81";
  gemini_teacher bad(o);
  try {
    bad.check_model();
    FAIL("a bad key passed the model check");
  } catch (const plare::usage_error& e) {
    CHECK(e.option() == "GEMINI_API_KEY");
    CHECK(std::string(e.what()).find("wrong-key-5d2c81") == std::string::npos);
  }
  const auto r = ask(bad, f.seg(0, 60), f.seg(1, 180));
  CHECK_FALSE(r.ok());
  CHECK(r.error.find("wrong-key-5d2c81") == std::string::npos);
  CHECK(r.raw.find("wrong-key-5d2c81") == std::string::npos);
  CHECK(bad.stop_reason().find("API_KEY_INVALID") != std::string::npos);
  CHECK(f.server.requests().size() == 2);  // the check and one request: no retries
}

TEST_CASE("the model check: a known model passes, a retired one fails before any pair") {
  fixture f;
  gemini_teacher ok(teacher_options(f.server));
  CHECK_NOTHROW(ok.check_model());
  auto o = teacher_options(f.server);
  o.model = "gemini-1.5-flash";
  gemini_teacher gone(o);
  try {
    gone.check_model();
    FAIL("a retired model passed");
  } catch (const plare::usage_error& e) {
    CHECK(e.option() == "model");
    CHECK(std::string(e.what()).find("not found for API version v1beta") != std::string::npos);
  }
}

TEST_CASE("the fake rejects what the real API rejects") {
  fixture f;
  client c(client_options{});
  auto post = [&](const std::string& body, std::vector<std::string> headers) {
    request r;
    r.url = f.server.base_url() + "/v1beta/models/gemini-test-flash:generateContent";
    r.headers = std::move(headers);
    r.body = body;
    return send_and_wait(c, r);
  };
  const std::vector<std::string> key{"Content-Type: application/json",
                                     "x-goog-api-key: " + f.server.key};
  const std::string text =
      R"({"contents":[{"role":"user","parts":[{"text":"hi"}]}],"generationConfig":{"includeThoughts":true}})";
  auto r = post(text, key);
  CHECK(r.status == 400);
  CHECK(r.body.find(
            R"(Unknown name \"includeThoughts\" at 'generation_config': Cannot find field.)") !=
        std::string::npos);
  r = post(R"({"contents":[{"role":"system","parts":[{"text":"hi"}]}]})", key);
  CHECK(r.status == 400);
  CHECK(r.body.find("Please use a valid role: user, model.") != std::string::npos);
  r = post(
      R"({"contents":[{"parts":[{"inlineData":{"mimeType":"image/png","data":"data:image/png;base64,AAAA"}}]}]})",
      key);
  CHECK(r.status == 400);
  CHECK(r.body.find("Base64 decoding failed") != std::string::npos);
  r = post(R"({"contents":[{"parts":[{"inline_data":{"mime_type":"png","data":"AAAA"}}]}]})", key);
  CHECK(r.body.find("Unsupported MIME type: png") != std::string::npos);
  r = post(R"({"contents":[]})", key);
  CHECK(r.body.find("contents is not specified") != std::string::npos);
  r = post(R"({"contents":[{"parts":[{"text":"hi"}]}]})", {"Content-Type: application/json"});
  CHECK(r.status == 403);
  CHECK(r.body.find("unregistered callers") != std::string::npos);
  r = post(R"({"contents":[{"parts":[{"text":"hi"}]}]})", {"x-goog-api-key: nope"});
  CHECK(r.status == 400);
  CHECK(r.body.find("API_KEY_INVALID") != std::string::npos);
  r = post(R"({"contents":[{"parts":[{"text":"hi"}]}],"bogus":1})", key);
  CHECK(r.status == 400);
  CHECK(r.attempts == 1);  // 400 is not retried
}

TEST_CASE("waits: RetryInfo and Retry-After are honoured, a 429 throttles every request") {
  fixture f;
  // RetryInfo "1s" and Retry-After: 2, measured on a clock 5 times faster than real time
  for (const auto& [kind, least] :
       {std::pair{fault::rate_limit, 1.0}, std::pair{fault::retry_after_503, 2.0}}) {
    f.server.reset_counts();
    f.server.faults = [kind = kind](const std::string&, int arrival) {
      return arrival == 1 ? kind : fault::none;
    };
    client_options o;
    o.time = std::make_shared<fast_clock>(5);
    o.retry_hint = [](const response& r) { return parse_api_error(r.body).retry_delay; };
    client c(o);
    request q;
    q.method = "GET";
    q.url = f.server.base_url() + "/v1beta/models/gemini-test-flash";
    q.headers = {"x-goog-api-key: " + f.server.key};
    q.method = "POST";
    q.url = f.server.base_url() + "/v1beta/models/gemini-test-flash:generateContent";
    q.body = R"({"contents":[{"parts":[{"text":"hello VERDICT=first."}]}]})";
    const auto r = send_and_wait(c, q);
    CHECK(r.ok());
    CHECK(r.attempts == 2);
    CHECK(r.waited_seconds >= least);
  }
  // the shared throttle: B, sent while A waits out its 429, is not sent before A's retry
  f.server.reset_counts();
  f.server.faults = [](const std::string& body, int arrival) {
    return arrival == 1 && body.find("request A") != std::string::npos ? fault::rate_limit
                                                                       : fault::none;
  };
  client_options o;
  o.time = std::make_shared<fast_clock>(4);  // RetryInfo 1 s = 250 ms real
  o.retry_hint = [](const response& r) { return parse_api_error(r.body).retry_delay; };
  client c(o);
  auto make = [&](const std::string& name) {
    request q;
    q.url = f.server.base_url() + "/v1beta/models/gemini-test-flash:generateContent";
    q.headers = {"x-goog-api-key: " + f.server.key};
    q.body = R"({"contents":[{"parts":[{"text":")" + name + R"( VERDICT=first."}]}]})";
    return q;
  };
  std::promise<response> pa, pb;
  c.send(make("request A"), [&](response x) { pa.set_value(std::move(x)); });
  while (f.server.requests().empty()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // A's 429 is back
  const auto sent_b = std::chrono::steady_clock::now();
  c.send(make("request B"), [&](response x) { pb.set_value(std::move(x)); });
  CHECK(pb.get_future().get().ok());
  const double b_took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - sent_b).count();
  CHECK(pa.get_future().get().ok());
  CHECK(b_took > 0.15);  // held back by A's throttle (250 ms real from A's 429)
}

TEST_CASE("--rpm caps attempts per minute of clock time") {
  fixture f;
  client_options o;
  auto clk = std::make_shared<fast_clock>(20);
  o.time = clk;
  o.rpm = 600;  // one per 0.1 s of clock time
  client c(o);
  const auto t0 = clk->now();
  std::vector<std::future<response>> all;
  std::vector<std::shared_ptr<std::promise<response>>> ps;
  for (int i = 0; i < 11; ++i) {
    auto p = std::make_shared<std::promise<response>>();
    all.push_back(p->get_future());
    request q;
    q.method = "GET";
    q.url = f.server.base_url() + "/v1beta/models/gemini-test-flash";
    q.headers = {"x-goog-api-key: " + f.server.key};
    c.send(q, [p](response x) { p->set_value(std::move(x)); });
    ps.push_back(p);
  }
  for (auto& x : all) CHECK(x.get().ok());
  CHECK(std::chrono::duration<double>(clk->now() - t0).count() >= 0.99);  // 10 spacings of 0.1 s
}

namespace {
/// Real time, noting the first wait the client's I/O loop asks for once `armed` (set from the
/// retry hint, which the client calls while it schedules a retry).
struct watching_clock final : plare::http::clock {
  mutable std::mutex m;
  mutable bool armed = false;
  mutable std::vector<double> asked;  ///< seconds, one per armed wait
  duration real(duration d) const override {
    std::lock_guard lk(m);
    if (armed) asked.push_back(std::chrono::duration<double>(d).count());
    armed = false;
    return d;
  }
};
}  // namespace

TEST_CASE("a retry is started when its backoff ends, not at the I/O loop's next idle wake-up") {
  // The loop used to take the next due retry into its poll before it read the completions, so a
  // retry that a failure scheduled waited out the idle poll (up to 1 s) instead of its backoff:
  // 2 s of the 2.2 s per fault kind in the fault tests, and up to 1 s more per retry for a user.
  fixture f;
  f.server.faults = [](const std::string&, int arrival) {
    return arrival == 1 ? fault::internal : fault::none;
  };
  auto clk = std::make_shared<watching_clock>();
  client_options o;
  o.time = clk;
  o.retry.base_seconds = 0.05;  // the backoff after the 500: U(0, 0.05 s)
  o.retry_hint = [clk](const response&) {
    std::lock_guard lk(clk->m);
    clk->armed = true;
    return -1.0;  // no hint of the server's
  };
  client c(o);
  request q;
  q.url = f.server.base_url() + "/v1beta/models/gemini-test-flash:generateContent";
  q.headers = {"x-goog-api-key: " + f.server.key};
  q.body = R"({"contents":[{"parts":[{"text":"hello VERDICT=first."}]}]})";
  const auto r = send_and_wait(c, q);
  CHECK(r.ok());
  CHECK(r.attempts == 2);
  std::lock_guard lk(clk->m);
  REQUIRE(clk->asked.size() == 1);
  CHECK(clk->asked[0] <= 0.05);  // the wait after the 500 is its backoff (before: the 1 h idle)
}

TEST_CASE(
    "a labelling run through the fake: frames from the data, labels by the rule, answers stored") {
  fixture f;
  f.server.faults = plare_test::fault_rate(0.2, plare_test::retryable_faults());
  const std::string dir =
      std::string(PLARE_TEST_BINARY_DIR) + "/tmp_gemini_run_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto o = teacher_options(f.server);
  o.dump_images = dir + "/images";
  o.price_in = 0.3;
  o.price_out = 2.5;
  gemini_teacher t(o);
  t.check_model();
  const plare::uniform_pair_sampler sampler{64, 3};
  plare::io::label_run_options opt;
  opt.store = dir + "/labels.store";
  opt.pairs = 40;
  opt.seed = 5;
  opt.max_in_flight = 8;
  opt.extra_settings = t.settings();
  const auto res =
      plare::io::run_labelling(f.ds, sampler, plare::plare_frames(), shade_renderer{}, t, opt);
  CHECK(res.summary.labelled == 40);
  CHECK(res.summary.failed == 0);
  CHECK(res.summary.mode.find("render(2)") != std::string::npos);
  for (plare::index k = 0; k < 40; ++k) {
    const auto p = sampler.pair(f.ds, k);
    const double a =
        f.ds.observations()(0, f.ds.episode(p.first.episode).begin + p.first.start + 63);
    const double b =
        f.ds.observations()(0, f.ds.episode(p.second.episode).begin + p.second.start + 63);
    const auto want = brighter({shade_frame(static_cast<int>(20 + 200 * a), 63)},
                               {shade_frame(static_cast<int>(20 + 200 * b), 63)});
    const auto& rec = *res.latest[static_cast<std::size_t>(k)];
    CAPTURE(k);
    CHECK(std::string(plare::to_string(rec.result.value->value)) == (want == "first"    ? "first"
                                                                     : want == "second" ? "second"
                                                                                        : "equal"));
    CHECK(nlohmann::json::parse(rec.result.raw).contains("analysis"));
  }
  CHECK(f.server.problems().empty());
  CHECK(f.server.answered_twice() == 0);
  // the fake counts a request until its handler returns; one the client gave up on (a reply
  // slower than its timeout, a cut connection) still runs there while the client sends its
  // retry, so each such fault may add one (TSan on a loaded machine: 9 seen, with slow faults)
  const auto faults = f.server.fault_counts();
  int abandoned = 0;
  for (const auto k :
       {plare_test::fault::slow, plare_test::fault::truncated, plare_test::fault::dropped})
    abandoned += faults.count(k) ? faults.at(k) : 0;
  CAPTURE(abandoned);
  CHECK(f.server.max_in_flight() <= 8 + abandoned);
  CHECK(t.usage().cost > 0);
  // the dump holds what was sent: 2 composites per pair
  int pngs = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/images"))
    pngs += e.path().extension() == ".png";
  std::set<std::pair<std::string, std::string>>
      distinct;  // a pair asked twice is dumped under one name
  for (plare::index k = 0; k < 40; ++k) {
    const auto p = sampler.pair(f.ds, k);
    auto n = [](const plare::segment_ref& s) {
      return std::to_string(s.episode) + "/" + std::to_string(s.start);
    };
    distinct.insert({n(p.first), n(p.second)});
  }
  CHECK(pngs == static_cast<int>(2 * distinct.size()));
  // the key is in no file
  std::ifstream in(opt.store, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  CHECK(ss.str().find(f.server.key) == std::string::npos);
  CHECK(ss.str().find("prompts_hash") != std::string::npos);
  std::filesystem::remove_all(dir);
}
}  // namespace gemini_fake_test

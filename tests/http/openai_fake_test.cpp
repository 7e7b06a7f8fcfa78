// SPDX-License-Identifier: MIT
// The OpenAI-compatible teacher (issue 18) without a network (request shapes, response and
// error parsing against the examples of vlm-api.md 2) and over loopback against the fake's
// chat/completions endpoints (/v1 with OpenAI errors, /v1beta/openai with Google's array-wrapped
// errors): faults and retries, the rule's labels through a labelling run, a bad key, an unknown
// model, a used-up quota; and, for both teachers, --stage2 conversation and --both-orders.
#include <doctest/doctest.h>

#include <unistd.h>

#include <fstream>
#include <plare/core/dataset.hpp>
#include <plare/http/gemini.hpp>
#include <plare/http/openai.hpp>
#include <plare/io/label_run.hpp>
#include <plare/select/frames.hpp>
#include <set>
#include <sstream>

#include "fake_gemini.hpp"
#include "shade_fixture.hpp"

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace openai_fake_test {
namespace {

using namespace plare::http;
using plare_test::fake_gemini;
using plare_test::fault;

using plare_test::brighter;
using plare_test::mean;
using plare_test::shade_dataset;
using plare_test::shade_frame;
using plare_test::shade_renderer;

openai_options oa_options(const fake_gemini& f, bool compat = false) {
  openai_options o;
  o.base_url = f.base_url() + (compat ? "/v1beta/openai" : "/v1");
  o.model = "gemini-test-flash";
  o.api_key = f.key;
  o.prompts = load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.total_timeout_ms =
      static_cast<long>(1000 * plare_test::time_scale());  // the fake's slow answer takes 1.5 s
  o.http.connect_timeout_ms = 5000;
  o.http.max_host_connections = 4;
  o.http.time = std::make_shared<fast_clock>(100);
  return o;
}
gemini_options gm_options(const fake_gemini& f) {
  gemini_options o;
  o.base_url = f.base_url();
  o.model = "gemini-test-flash";
  o.api_key = f.key;
  o.prompts = load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.total_timeout_ms = static_cast<long>(1000 * plare_test::time_scale());
  o.http.connect_timeout_ms = 5000;
  o.http.max_host_connections = 4;
  o.http.time = std::make_shared<fast_clock>(100);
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
  /// What the rule says for pair k of `sampler`, as the store writes it.
  std::string expected(const plare::uniform_pair_sampler& sampler, plare::index k) const {
    const auto p = sampler.pair(ds, k);
    const double a = ds.observations()(0, ds.episode(p.first.episode).begin + p.first.start + 63);
    const double b = ds.observations()(0, ds.episode(p.second.episode).begin + p.second.start + 63);
    const auto want = brighter({shade_frame(static_cast<int>(20 + 200 * a), 63)},
                               {shade_frame(static_cast<int>(20 + 200 * b), 63)});
    return want == "first" ? "first" : want == "second" ? "second" : "equal";
  }
  std::string dir(const std::string& name) const {
    const auto d =
        std::string(PLARE_TEST_BINARY_DIR) + "/tmp_" + name + "_" + std::to_string(::getpid());
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
  }
};

template <class T>
plare::io::label_run_result run(fixture& f, T& teacher, const std::string& dir, plare::index pairs,
                                plare::index in_flight = 8) {
  const plare::uniform_pair_sampler sampler{64, 3};
  plare::io::label_run_options opt;
  opt.store = dir + "/labels.store";
  opt.pairs = pairs;
  opt.seed = 5;
  opt.max_in_flight = in_flight;
  opt.extra_settings = teacher.settings();
  return plare::io::run_labelling(f.ds, sampler, plare::plare_frames(), shade_renderer{}, teacher,
                                  opt);
}

std::set<std::string> keys(const nlohmann::json& j) {
  std::set<std::string> k;
  for (auto it = j.begin(); it != j.end(); ++it) k.insert(it.key());
  return k;
}

}  // namespace

TEST_CASE("openai: the request shapes of vlm-api.md 2.1; parsing of 2.2 and of the error shapes") {
  fixture f;
  auto o = oa_options(f.server);
  o.images = image_mode::separate;
  openai_teacher t(o);
  auto a = f.seg(0, 40), b = f.seg(1, 200);
  const auto body = t.stage1_body(a, b);
  CHECK(keys(body) == std::set<std::string>{"model", "messages", "temperature",
                                            "max_tokens"});  // no response_format for an analysis
  REQUIRE(body["messages"].size() == 2);
  CHECK(body["messages"][0]["role"] == "system");
  CHECK(body["messages"][0]["content"].is_string());
  const auto& parts = body["messages"][1]["content"];
  REQUIRE(parts.size() == 1 + 6 + 1 + 6 + 1);  // captions before each of the 6 frames
  int images = 0;
  for (const auto& p : parts) {
    if (p["type"] == "text") continue;
    REQUIRE(p["type"] == "image_url");
    const std::string url = p["image_url"]["url"];
    REQUIRE(url.rfind("data:image/png;base64,", 0) == 0);  // here the data-URL prefix is required
    const auto img = plare::image::decode_png(*base64_decode(url.substr(22)));
    CHECK(img.pixels == (images < 3 ? a : b).frames()[static_cast<std::size_t>(images % 3)].pixels);
    ++images;
  }
  CHECK(images == 6);
  const auto s2 = t.stage2_body("clip 2 opens it, VERDICT=second.");
  CHECK(s2["messages"][1]["content"].get<std::string>().find("VERDICT=second") !=
        std::string::npos);
  CHECK(s2["response_format"]["type"] == "json_schema");
  CHECK(s2["response_format"]["json_schema"]["schema"]["properties"]["label"]["enum"] ==
        nlohmann::json::parse(R"(["first","second","no difference"])"));
  CHECK(body.dump().find(f.server.key) == std::string::npos);
  // the requests carry the key in the Bearer header only
  const auto req = t.protocol().make_request("{}");
  CHECK(req.url == f.server.base_url() + "/v1/chat/completions");
  CHECK(std::find(req.headers.begin(), req.headers.end(),
                  "Authorization: Bearer " + f.server.key) != req.headers.end());

  // vlm-api.md 2.2's response, a reasoning server's, a <think> left in the content, a refusal
  const auto ans = t.protocol().parse(
      R"({"id": "chatcmpl-1", "object": "chat.completion", "created": 1735142223, "model": "m",
    "choices": [{"index": 0, "message": {"role": "assistant", "content": "{\"label\":\"second\"}", "reasoning_content": "hmm"},
                 "finish_reason": "stop"}],
    "usage": {"prompt_tokens": 1200, "completion_tokens": 8, "total_tokens": 1208}})");
  CHECK(ans.parsed);
  CHECK(parse_label(ans.text) == plare::label::second());
  CHECK(ans.thoughts == "hmm");
  CHECK(ans.prompt_tokens == 1200);
  CHECK(ans.output_tokens == 8);
  const auto think = t.protocol().parse(
      R"({"choices":[{"message":{"role":"assistant","content":"<think>clip 1?</think>\nfirst"},"finish_reason":"stop"}]})");
  CHECK(parse_label(think.text) == plare::label::first());
  CHECK(think.thoughts.find("clip 1?") != std::string::npos);
  const auto refused = t.protocol().parse(
      R"({"choices":[{"message":{"role":"assistant","content":null,"refusal":"no"},"finish_reason":"stop"}]})");
  CHECK_FALSE(refused.has_text());
  CHECK(refused.no_text.find("refused") != std::string::npos);
  const auto cut = t.protocol().parse(
      R"({"choices":[{"message":{"role":"assistant","content":""},"finish_reason":"length"}]})");
  CHECK(cut.no_text.find("length") != std::string::npos);
  // errors: OpenAI's, vLLM's top-level, Gemini's array-wrapped envelope
  CHECK(
      parse_openai_error(
          R"({"error":{"message":"Incorrect API key provided","type":"invalid_request_error","param":null,"code":"invalid_api_key"}})")
          .code == "invalid_api_key");
  CHECK(parse_openai_error(
            R"({"object":"error","message":"model too busy","type":"BadRequestError","code":400})")
            .message == "model too busy");
  const auto g = parse_openai_error(
      R"([{"error":{"code":429,"message":"Resource has been exhausted (e.g. check quota).","status":"RESOURCE_EXHAUSTED"}}])");
  CHECK(g.type == "RESOURCE_EXHAUSTED");
  CHECK(g.code == "429");
  CHECK_FALSE(parse_openai_error("<html>502</html>").json);
  // a bad response_format or detail is refused, naming the option
  auto bad = oa_options(f.server);
  bad.response_format = "yaml";
  CHECK_THROWS_AS(openai_teacher{bad}, plare::usage_error);
  auto nomodel = oa_options(f.server);
  nomodel.model.clear();
  CHECK_THROWS_AS(openai_teacher{nomodel}, plare::usage_error);
}

TEST_CASE("openai: every retryable fault once on both endpoints, then the rule's label") {
  fixture f;
  // every kind on /v1; on Gemini's endpoint the kinds whose shape differs there (its errors)
  const std::vector<fault> compat_kinds{fault::rate_limit, fault::internal, fault::overloaded,
                                        fault::retry_after_503};
  for (const bool compat : {false, true})
    for (const fault kind : compat ? compat_kinds : plare_test::retryable_faults()) {
      CAPTURE(compat);
      CAPTURE(plare_test::fault_name(kind));
      f.server.reset_counts();
      f.server.faults = [kind](const std::string&, int arrival) {
        return arrival == 1 ? kind : fault::none;
      };
      openai_teacher t(oa_options(f.server, compat));
      plare::rng g(1);
      const auto r = t.label(f.seg(0, 40), f.seg(1, 200), g);
      REQUIRE_MESSAGE(r.ok(), r.error);
      CHECK(*r.value == plare::label::second());
      CHECK(f.server.fault_counts()[kind] == 2);  // once per stage
    }
  CHECK(f.server.problems().empty());
}

TEST_CASE("openai: a bad key, an unknown model, a used-up quota and a blocked answer") {
  fixture f;
  auto o = oa_options(f.server);
  o.api_key = "wrong-key-4411";
  openai_teacher bad(o);
  try {
    bad.check_model();
    FAIL("no error");
  } catch (const plare::usage_error& e) {
    CHECK(std::string(e.what()).find("OPENAI_API_KEY") != std::string::npos);
    CHECK(std::string(e.what()).find("wrong-key-4411") == std::string::npos);
  }
  plare::rng g(1);
  const auto r = bad.label(f.seg(0, 40), f.seg(1, 200), g);
  CHECK_FALSE(r.ok());
  CHECK(bad.stop_reason().find("OPENAI_API_KEY") != std::string::npos);
  auto m = oa_options(f.server);
  m.model = "no-such-model";
  openai_teacher gone(m);
  CHECK_THROWS_AS(gone.check_model(), plare::usage_error);
  openai_teacher compat(oa_options(f.server, true));  // Gemini's list names models "models/..."
  CHECK_NOTHROW(compat.check_model());
  for (const bool c : {false, true}) {
    CAPTURE(c);
    f.server.reset_counts();
    f.server.faults = [](const std::string&, int) { return fault::daily_quota; };
    openai_teacher q(oa_options(f.server, c));
    const auto qr = q.label(f.seg(0, 40), f.seg(1, 200), g);
    CHECK_FALSE(qr.ok());
    CHECK(f.server.requests().size() == 1);  // not retried
    CHECK(q.stop_reason().find("quota") != std::string::npos);
  }
  for (const fault kind :
       {fault::blocked, fault::max_tokens, fault::safety_finish, fault::malformed_200}) {
    CAPTURE(plare_test::fault_name(kind));
    f.server.faults = [kind](const std::string&, int) { return kind; };
    openai_teacher t(oa_options(f.server));
    const auto br = t.label(f.seg(0, 40), f.seg(1, 200), g);
    CHECK_FALSE(br.ok());  // a failure, never a label
    CHECK(t.stop_reason().empty());
  }
}

TEST_CASE(
    "openai: a labelling run with 20% faults gives the rule's labels; plain output parsed too") {
  fixture f;
  f.server.faults = plare_test::fault_rate(0.2, plare_test::retryable_faults());
  for (const std::string format : {"json_schema", "none"}) {
    CAPTURE(format);
    f.server.reset_counts();
    const auto dir = f.dir("openai_run_" + format);
    auto o = oa_options(f.server);
    o.response_format = format;
    openai_teacher t(o);
    t.check_model();
    const auto res = run(f, t, dir, 40);
    CHECK(res.summary.labelled == 40);
    const plare::uniform_pair_sampler sampler{64, 3};
    for (plare::index k = 0; k < 40; ++k) {
      const auto& rec = *res.latest[static_cast<std::size_t>(k)];
      CAPTURE(k);
      REQUIRE_MESSAGE(rec.result.ok(), rec.result.error);
      CHECK(std::string(plare::to_string(rec.result.value->value)) == f.expected(sampler, k));
      const auto raw = nlohmann::json::parse(rec.result.raw);
      CHECK(raw["analysis"].get<std::string>().find("<think>") ==
            std::string::npos);  // moved to thoughts
      CHECK(raw.contains("thoughts"));
    }
    CHECK(f.server.problems().empty());
    CHECK(f.server.answered_twice() == 0);
    for (const auto& q : f.server.requests()) CHECK(q.bearer == f.server.key);
    std::ifstream in(dir + "/labels.store", std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    CHECK(ss.str().find(f.server.key) == std::string::npos);
    std::filesystem::remove_all(dir);
  }
}

TEST_CASE(
    "--stage2 conversation, both teachers: images, the model's own turn and the question in one "
    "request") {
  fixture f;
  f.server.faults = plare_test::fault_rate(0.1, {fault::overloaded, fault::rate_limit});
  auto check_run = [&](auto& t, const std::string& name, const std::string& turn_role) {
    f.server.reset_counts();
    const auto dir = f.dir(name);
    const auto res = run(f, t, dir, 16);
    const plare::uniform_pair_sampler sampler{64, 3};
    for (plare::index k = 0; k < 16; ++k) {
      const auto& rec = *res.latest[static_cast<std::size_t>(k)];
      REQUIRE_MESSAGE(rec.result.ok(), rec.result.error);
      CHECK(std::string(plare::to_string(rec.result.value->value)) == f.expected(sampler, k));
    }
    CHECK(f.server.problems().empty());
    int conversations = 0;
    for (const auto& q : f.server.requests()) {
      if (q.method != "POST" || q.injected != fault::none) continue;
      const auto j = nlohmann::json::parse(q.body);
      const auto& turns = j.contains("contents") ? j["contents"] : j["messages"];
      bool has_turn = false;
      for (const auto& m : turns) has_turn |= m["role"] == turn_role;
      if (!has_turn) continue;
      ++conversations;
      CHECK(q.has_images);  // the images again
      CHECK(turns.back()["role"] == "user");
    }
    CHECK(conversations >= 16);
    CHECK(t.name().find("stage2=conversation") != std::string::npos);
    CHECK(t.settings()["stage2"] == "conversation");
    std::filesystem::remove_all(dir);
  };
  auto o = oa_options(f.server);
  o.stage2 = stage2_mode::conversation;
  openai_teacher oa(o);
  check_run(oa, "conv_openai", "assistant");
  auto g = gm_options(f.server);
  g.stage2 = stage2_mode::conversation;
  gemini_teacher gm(g);
  check_run(gm, "conv_gemini", "model");
  // a prompt file without the conversation question is refused, naming the section
  auto p = oa_options(f.server);
  p.stage2 = stage2_mode::conversation;
  p.prompts.sections.erase("stage2.conversation");
  CHECK_THROWS_AS(openai_teacher{p}, plare::data_error);
  // the defaults keep the names stores were made with
  CHECK(openai_teacher(oa_options(f.server)).name().find("stage2") == std::string::npos);
  CHECK(gemini_teacher(gm_options(f.server)).settings().count("stage2") == 0);
}

TEST_CASE(
    "--both-orders: a judge always answering 'first' gives only equal labels, agreement 0%; the "
    "rule's labels otherwise") {
  fixture f;
  f.server.faults = plare_test::fault_rate(0.1, {fault::overloaded, fault::dropped});
  const plare::uniform_pair_sampler sampler{64, 3};
  auto stats_of = [](const plare::io::label_run_result& res) {
    both_orders_stats s;
    for (const auto& r : res.latest)
      if (r) s.add(r->result.raw);
    return s;
  };
  for (const bool native : {false, true}) {
    CAPTURE(native);
    // the biased judge
    f.server.rule = [](const std::vector<plare::rgb_image>&, const std::vector<plare::rgb_image>&) {
      return std::string("first");
    };
    f.server.reset_counts();
    auto dir = f.dir(native ? "both_gm_biased" : "both_oa_biased");
    auto oa = oa_options(f.server);
    oa.both_orders = true;
    auto gm = gm_options(f.server);
    gm.both_orders = true;
    auto run_one = [&](const std::string& d) {
      if (native) {
        gemini_teacher t(gm);
        CHECK(t.name().find("orders=both") != std::string::npos);
        return run(f, t, d, 30);
      }
      openai_teacher t(oa);
      return run(f, t, d, 30);
    };
    auto res = run_one(dir);
    REQUIRE(res.summary.labelled == 30);
    CHECK(res.preferences.counts().equal == 30);  // 100% equal
    auto s = stats_of(res);
    CHECK(s.pairs == 30);
    CHECK(s.agreement() == 0.0);
    CHECK(s.first_share_ab() == 1.0);
    CHECK(s.first_share_ba() == 1.0);
    // both answers are stored
    const auto raw = nlohmann::json::parse(res.latest[0]->result.raw);
    CHECK(raw["ab"].contains("analysis"));
    CHECK(raw["ba"].contains("analysis"));
    CHECK(raw["answer_ab"] == "first");
    CHECK(raw["answer_ba"] == "first");
    std::filesystem::remove_all(dir);
    // the brighter rule: every label is the rule's, every pair agrees
    f.server.rule = brighter;
    f.server.reset_counts();
    dir = f.dir(native ? "both_gm_rule" : "both_oa_rule");
    res = run_one(dir);
    REQUIRE(res.summary.labelled == 30);
    for (plare::index k = 0; k < 30; ++k)
      CHECK(std::string(
                plare::to_string(res.latest[static_cast<std::size_t>(k)]->result.value->value)) ==
            f.expected(sampler, k));
    s = stats_of(res);
    CHECK(s.agreement() == 1.0);
    CHECK(f.server.problems().empty());
    CHECK(f.server.answered_twice() == 0);
    std::filesystem::remove_all(dir);
  }
}

TEST_CASE(
    "--stage2 conversation bodies: Gemini replays the model's content exactly (thought signatures "
    "kept)") {
  fixture f;
  auto g = gm_options(f.server);
  g.stage2 = stage2_mode::conversation;
  gemini_teacher gm(g);
  auto a = f.seg(0, 40), b = f.seg(1, 200);
  gm.prepare(a);
  gm.prepare(b);
  const auto first = gm.stage1_body(a, b);
  const auto reply = gm.protocol().parse(R"({"candidates": [{"content": {"role": "model", "parts": [
      {"text": "**Comparing** ...", "thought": true},
      {"text": "Clip 2 opens the drawer further.", "thoughtSignature": "c2lnbmF0dXJl"}]},
    "finishReason": "STOP", "index": 0}], "usageMetadata": {"promptTokenCount": 1650, "candidatesTokenCount": 120}})");
  REQUIRE(reply.has_text());
  const auto body = gm.conversation_body(first, reply);
  REQUIRE(body["contents"].size() == 3);
  CHECK(body["contents"][0] == first["contents"][0]);  // the images again, unchanged
  CHECK(body["contents"][1] == nlohmann::json::parse(R"({"role": "model", "parts": [
      {"text": "**Comparing** ...", "thought": true},
      {"text": "Clip 2 opens the drawer further.", "thoughtSignature": "c2lnbmF0dXJl"}]})"));
  CHECK(body["contents"][2]["role"] == "user");
  CHECK(body["contents"][2]["parts"][0]["text"].get<std::string>().find("\"open the drawer\"") !=
        std::string::npos);
  CHECK(body["generationConfig"]["responseMimeType"] == "text/x.enum");
  // OpenAI: the analysis text as the assistant's turn (no reasoning sent back), then the question
  auto o = oa_options(f.server);
  o.stage2 = stage2_mode::conversation;
  openai_teacher oa(o);
  const auto ofirst = oa.stage1_body(a, b);
  const auto oreply = oa.protocol().parse(
      R"({"choices":[{"message":{"role":"assistant","content":"Clip 2 is further.","reasoning_content":"r"},"finish_reason":"stop"}]})");
  const auto obody = oa.conversation_body(ofirst, oreply);
  REQUIRE(obody["messages"].size() == 4);
  CHECK(obody["messages"][1] == ofirst["messages"][1]);
  CHECK(obody["messages"][2] ==
        nlohmann::json::parse(R"({"role":"assistant","content":"Clip 2 is further."})"));
  CHECK(obody["messages"][3]["role"] == "user");
  CHECK(obody["response_format"]["type"] == "json_schema");
  CHECK(obody["max_tokens"] == 256);
}

TEST_CASE(
    "openai: a server that rejects response_format: the request once more without it, plain "
    "parsing for the rest of the run") {
  fixture f;
  const plare::uniform_pair_sampler sampler{64, 3};
  // what counts as a rejection: a 400/422 naming response_format; not other 400s, not a 429
  auto resp = [](long status, std::string body) {
    response r;
    r.status = status;
    r.body = std::move(body);
    return r;
  };
  CHECK(rejects_response_format(resp(
      400,
      R"({"error":{"message":"Invalid parameter","type":"invalid_request_error","param":"response_format","code":null}})")));
  CHECK(rejects_response_format(resp(
      422,
      R"({"detail":[{"loc":["body","response_format"],"msg":"extra fields not permitted"}]})")));
  CHECK_FALSE(rejects_response_format(resp(
      400,
      R"({"error":{"message":"Invalid 'max_tokens': integer below minimum value.","type":"invalid_request_error"}})")));
  CHECK_FALSE(rejects_response_format(
      resp(429, R"({"error":{"message":"response_format rate limit","type":"requests"}})")));
  for (const std::string shape : {"openai", "vllm", "llamacpp"}) {
    CAPTURE(shape);
    f.server.reset_counts();
    f.server.reject_response_format = shape;
    f.server.faults = plare_test::fault_rate(0.1, {fault::overloaded});
    const auto dir = f.dir("openai_rf_" + shape);
    openai_teacher t(oa_options(f.server));
    CHECK(t.format_fallback().empty());
    const auto res = run(f, t, dir, 20, 4);
    REQUIRE(res.summary.labelled == 20);
    for (plare::index k = 0; k < 20; ++k) {
      const auto& rec = *res.latest[static_cast<std::size_t>(k)];
      REQUIRE_MESSAGE(rec.result.ok(), rec.result.error);
      CHECK(std::string(plare::to_string(rec.result.value->value)) == f.expected(sampler, k));
      CHECK(nlohmann::json::parse(rec.result.raw)
                .contains("response_format"));  // the record says how it was asked
    }
    // rejected at most once per request in flight when the first rejection came back; every
    // later label request went without response_format
    const int rejected = f.server.format_rejections();
    CHECK(rejected >= 1);
    CHECK(rejected <= 4);
    int with_format = 0, label_requests = 0;
    for (const auto& q : f.server.requests()) {
      if (q.method != "POST" || q.has_images) continue;
      ++label_requests;
      with_format += q.body.find("\"response_format\"") != std::string::npos;
    }
    CHECK(with_format == rejected);
    CHECK(label_requests >= 20 + rejected);
    CHECK(t.format_fallback().find("rejected response_format json_schema (HTTP 400") !=
          std::string::npos);
    CHECK(f.server.problems().empty());
    std::filesystem::remove_all(dir);
  }
  // asking without response_format to begin with: nothing is rejected, nothing to fall back from
  f.server.reset_counts();
  const auto dir = f.dir("openai_rf_none");
  auto o = oa_options(f.server);
  o.response_format = "none";
  openai_teacher plain(o);
  const auto res = run(f, plain, dir, 8, 4);
  CHECK(res.summary.labelled == 8);
  CHECK(f.server.format_rejections() == 0);
  CHECK(plain.format_fallback().empty());
  CHECK_FALSE(nlohmann::json::parse(res.latest[0]->result.raw).contains("response_format"));
  std::filesystem::remove_all(dir);
  f.server.reject_response_format.clear();
}
}  // namespace openai_fake_test

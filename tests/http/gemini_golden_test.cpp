// SPDX-License-Identifier: MIT
// The Gemini teacher without a network: request bodies and response parsing against the fixed
// examples of vlm-api.md 1.2, 1.5 and 1.6 (so the client is not only checked against a fake
// written with it), answer parsing, base64, the composite image and its font, prompt files.
#include <doctest/doctest.h>

#include <plare/core/dataset.hpp>
#include <plare/http/gemini.hpp>
#include <plare/vision/composite.hpp>
#include <set>

namespace {

using namespace plare::http;

/// A dataset of 2 episodes x 80 steps, states present (the frames here are synthetic).
plare::trajectory_dataset<double> tiny_dataset() {
  plare::trajectory_dataset<double> ds(2, 1, 1, true);
  for (int e = 0; e < 2; ++e) {
    Eigen::MatrixXd obs = Eigen::MatrixXd::Random(2, 80), act = Eigen::MatrixXd::Zero(1, 80),
                    st = Eigen::MatrixXd::Zero(1, 80);
    Eigen::VectorXd rew = Eigen::VectorXd::Ones(80);
    ds.add_episode(obs, act, rew, st, std::vector<std::uint8_t>(80, 0));
  }
  return ds;
}

plare::rgb_image solid(int w, int h, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
  plare::rgb_image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      auto* p = img.at(x, y);
      p[0] = r, p[1] = static_cast<std::uint8_t>(g + x % 7),
      p[2] = static_cast<std::uint8_t>(b + y % 5);
    }
  return img;
}

plare::rendered_segment<double> segment(const plare::trajectory_dataset<double>& ds, int episode,
                                        std::uint8_t shade) {
  plare::segment_view<double> v(ds, {episode, 0, 64});
  std::vector<plare::rgb_image> frames{solid(200, 200, shade, 10, 20),
                                       solid(200, 200, shade, 60, 70),
                                       solid(200, 200, shade, 110, 120)};
  return {v, {0, 36, 63}, std::move(frames)};
}

gemini_options options(std::string model = "gemini-2.5-flash") {
  gemini_options o;
  o.base_url = "http://127.0.0.1:9";  // never contacted here
  o.model = std::move(model);
  o.api_key = "golden-secret-key-0123";
  o.prompts = load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  return o;
}

std::set<std::string> keys(const nlohmann::json& j) {
  std::set<std::string> k;
  for (auto it = j.begin(); it != j.end(); ++it) k.insert(it.key());
  return k;
}

}  // namespace

TEST_CASE("base64: both alphabets, with or without padding, and nothing else") {
  const std::string s("\xfb\xff\x00plare!", 9);
  const std::string enc = base64_encode(std::string_view(s.data(), s.size()));
  CHECK(enc == "+/8AcGxhcmUh");
  CHECK(*base64_decode(enc) == std::vector<std::uint8_t>(s.begin(), s.end()));
  CHECK(*base64_decode("-_8AcGxhcmUh") ==
        std::vector<std::uint8_t>(s.begin(), s.end()));  // URL-safe
  CHECK(base64_encode("ab") == "YWI=");
  CHECK(*base64_decode("YWI") == std::vector<std::uint8_t>{'a', 'b'});
  CHECK(*base64_decode("YWI=") == std::vector<std::uint8_t>{'a', 'b'});
  CHECK_FALSE(base64_decode("data:image/png;base64,YWI="));
  CHECK_FALSE(base64_decode("Y=I="));
  CHECK_FALSE(base64_decode("YWJjZ"));
}

TEST_CASE("the response of vlm-api.md 1.5: thought parts skipped, tokens counted") {
  const std::string body = R"({
  "candidates": [{
    "content": {"role": "model", "parts": [
      {"text": "**Comparing drawer states** ...", "thought": true},
      {"text": "Segment B opens the drawer further ... 1", "thoughtSignature": "c2ln"}
    ]},
    "finishReason": "STOP",
    "index": 0,
    "safetyRatings": [{"category": "HARM_CATEGORY_HARASSMENT", "probability": "NEGLIGIBLE"}]
  }],
  "usageMetadata": {
    "promptTokenCount": 1650, "candidatesTokenCount": 120, "totalTokenCount": 1819,
    "thoughtsTokenCount": 49,
    "promptTokensDetails": [{"modality": "TEXT", "tokenCount": 102}, {"modality": "IMAGE", "tokenCount": 1548}]
  },
  "modelVersion": "gemini-2.5-flash",
  "responseId": "abc"
})";
  const auto a = parse_generate_response(body);
  CHECK(a.parsed);
  CHECK(a.text == "Segment B opens the drawer further ... 1");
  CHECK(a.thoughts == "**Comparing drawer states** ...");
  CHECK(a.finish_reason == "STOP");
  CHECK(a.prompt_tokens == 1650);
  CHECK(a.output_tokens == 120 + 49);  // thinking is billed as output
  CHECK(a.model_version == "gemini-2.5-flash");

  const auto blocked =
      parse_generate_response(R"({"promptFeedback":{"blockReason":"SAFETY","safetyRatings":[]}})");
  CHECK(blocked.parsed);
  CHECK_FALSE(blocked.has_text());
  CHECK(blocked.block_reason == "SAFETY");
  const auto trunc = parse_generate_response(
      R"({"candidates":[{"content":{"role":"model"},"finishReason":"MAX_TOKENS"}]})");
  CHECK_FALSE(trunc.has_text());
  CHECK(trunc.finish_reason == "MAX_TOKENS");
  CHECK_FALSE(parse_generate_response(R"({"candidates":[{"content":{"ro)").parsed);
}

TEST_CASE("error bodies of vlm-api.md 1.6: RetryInfo, quota ids, array wrapping, HTML") {
  const std::string e429 = R"({"error": {"code": 429,
  "message": "You exceeded your current quota, please check your plan and billing details. For more information on this error, head to: https://ai.google.dev/gemini-api/docs/rate-limits.",
  "status": "RESOURCE_EXHAUSTED",
  "details": [
    {"@type": "type.googleapis.com/google.rpc.QuotaFailure",
     "violations": [{"quotaMetric": "generativelanguage.googleapis.com/generate_content_free_tier_requests",
                     "quotaId": "GenerateRequestsPerMinutePerProjectPerModel-FreeTier",
                     "quotaDimensions": {"location": "global", "model": "gemini-2.5-flash"},
                     "quotaValue": "10"}]},
    {"@type": "type.googleapis.com/google.rpc.Help",
     "links": [{"description": "Learn more about Gemini API quotas", "url": "https://ai.google.dev/gemini-api/docs/rate-limits"}]},
    {"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": "15s"}]}})";
  const auto e = parse_api_error(e429);
  CHECK(e.json);
  CHECK(e.code == 429);
  CHECK(e.status == "RESOURCE_EXHAUSTED");
  CHECK(e.retry_delay == doctest::Approx(15.0));
  REQUIRE(e.quota_ids.size() == 1);
  CHECK_FALSE(is_daily_quota(e));
  CHECK(parse_duration_seconds("0.5s") == doctest::Approx(0.5));
  CHECK(parse_duration_seconds("15") < 0);

  const auto day = parse_api_error(
      R"([{"error":{"code":429,"status":"RESOURCE_EXHAUSTED","message":"x","details":[{"@type":"type.googleapis.com/google.rpc.QuotaFailure","violations":[{"quotaId":"GenerateRequestsPerDayPerProjectPerModel-FreeTier"}]}]}}])");
  CHECK(day.json);  // array-wrapped
  CHECK(is_daily_quota(day));

  const auto key = parse_api_error(
      R"({"error":{"code":400,"message":"API key not valid. Please pass a valid API key.","status":"INVALID_ARGUMENT","details":[{"@type":"type.googleapis.com/google.rpc.ErrorInfo","reason":"API_KEY_INVALID","domain":"googleapis.com","metadata":{"service":"generativelanguage.googleapis.com"}}]}})");
  REQUIRE(key.reasons.size() == 1);
  CHECK(key.reasons[0] == "API_KEY_INVALID");
  CHECK_FALSE(parse_api_error("<html><body>502 Bad Gateway</body></html>").json);
}

TEST_CASE("answer parsing accepts what models return, and nothing else") {
  using plare::label;
  CHECK(parse_label("second") == label::second());
  CHECK(parse_label("  \"first\"\n") == label::first());
  CHECK(parse_label("'second'") == label::second());
  CHECK(parse_label("no difference") == label::equal());
  CHECK(parse_label("No Difference.") == label::equal());
  CHECK(parse_label(R"({"label": "second"})") == label::second());
  CHECK(parse_label("```json\n{\"label\": \"first\"}\n```") == label::first());
  CHECK(parse_label("Segment 2") == label::second());
  CHECK(parse_label("**Clip 1**") == label::first());
  CHECK(parse_label("2") == label::second());
  CHECK(parse_label("<think>clip 1 looks closed</think>second") == label::second());
  CHECK(parse_label("Clip 2 opens the drawer further.\nAnswer: second") == label::second());
  CHECK_FALSE(parse_label(""));
  CHECK_FALSE(parse_label("0"));  // PLARE's 0/1 codes are ambiguous with our 1/2 numbering: refused
  CHECK_FALSE(parse_label("I think both are somewhat similar but clip 2 might be better"));
  CHECK_FALSE(parse_label("third"));
}

TEST_CASE("the stage-1 body has the shape of vlm-api.md 1.2 and our images") {
  const auto ds = tiny_dataset();
  auto a = segment(ds, 0, 30), b = segment(ds, 1, 200);
  gemini_teacher t(options());
  t.prepare(a);
  t.prepare(b);
  REQUIRE(a.images.size() == 1);
  const auto body = t.stage1_body(a, b);
  CHECK(keys(body) == std::set<std::string>{"systemInstruction", "contents", "generationConfig",
                                            "safetySettings"});
  REQUIRE(body["contents"].size() == 1);
  CHECK(body["contents"][0]["role"] == "user");
  const auto& parts = body["contents"][0]["parts"];
  // text, image A, text, image B, question: PLARE's five items (algorithm.md D.3)
  REQUIRE(parts.size() == 5);
  for (int i : {0, 2, 4}) CHECK(keys(parts[i]) == std::set<std::string>{"text"});
  for (int i : {1, 3}) {
    CHECK(keys(parts[i]) == std::set<std::string>{"inlineData"});
    CHECK(keys(parts[i]["inlineData"]) == std::set<std::string>{"mimeType", "data"});
    CHECK(parts[i]["inlineData"]["mimeType"] == "image/png");
    const std::string data = parts[i]["inlineData"]["data"];
    CHECK(data.rfind("data:", 0) != 0);  // raw base64, no data-URL prefix
    const auto png = base64_decode(data);
    REQUIRE(png);
    const auto img = plare::image::decode_png(*png);
    CHECK(img.width == 670);
    CHECK(img.height == 310);
    // frame 2 of segment B cut out of what was sent is the frame itself, pixel for pixel
    const plare::composite_layout L{200, 200, 3};
    CHECK(plare::composite_frame(img, L, 2).pixels == (i == 1 ? a : b).frames()[2].pixels);
  }
  CHECK(parts[4]["text"].get<std::string>().find("[open the drawer]") != std::string::npos);
  CHECK(parts[0]["text"].get<std::string>().find("3 key frames") != std::string::npos);
  // generationConfig of vlm-api.md 1.2 for a 2.5 flash model, and its safety settings exactly
  const auto& g = body["generationConfig"];
  CHECK(keys(g) == std::set<std::string>{"temperature", "maxOutputTokens", "candidateCount",
                                         "thinkingConfig"});
  CHECK(g["temperature"] == 0.0);
  CHECK(g["candidateCount"] == 1);
  CHECK(g["thinkingConfig"] == nlohmann::json{{"thinkingBudget", 0}});
  const auto reference = nlohmann::json::parse(R"([
    {"category": "HARM_CATEGORY_HARASSMENT",        "threshold": "BLOCK_NONE"},
    {"category": "HARM_CATEGORY_HATE_SPEECH",       "threshold": "BLOCK_NONE"},
    {"category": "HARM_CATEGORY_SEXUALLY_EXPLICIT", "threshold": "BLOCK_NONE"},
    {"category": "HARM_CATEGORY_DANGEROUS_CONTENT", "threshold": "BLOCK_NONE"}])");
  CHECK(body["safetySettings"] == reference);
  CHECK(keys(body["systemInstruction"]) == std::set<std::string>{"parts"});
  // the key is never in a body
  CHECK(body.dump().find("golden-secret-key-0123") == std::string::npos);
}

TEST_CASE("separate images: a caption before each frame; stage 2 is text with the enum") {
  const auto ds = tiny_dataset();
  auto a = segment(ds, 0, 30), b = segment(ds, 1, 200);
  auto o = options("gemini-3.5-flash");
  o.images = image_mode::separate;
  gemini_teacher t(o);
  const auto body = t.stage1_body(a, b);  // unprepared segments are encoded on the spot
  const auto& parts = body["contents"][0]["parts"];
  REQUIRE(parts.size() == 1 + 6 + 1 + 6 + 1);
  CHECK(parts[1]["text"] == "Clip 1, frame 1 of 3 (step 0 of the clip):");
  CHECK(parts[5]["text"] == "Clip 1, frame 3 of 3 (step 63 of the clip):");
  CHECK(plare::image::decode_png(*base64_decode(parts[6]["inlineData"]["data"].get<std::string>()))
            .pixels == a.frames()[2].pixels);
  // gemini-3: no temperature (the API default 1.0), a thinking level
  const auto& g = body["generationConfig"];
  CHECK_FALSE(g.contains("temperature"));
  CHECK(g["thinkingConfig"] == nlohmann::json{{"thinkingLevel", "LOW"}});

  const auto s2 = t.stage2_body("clip 2 opens the drawer, VERDICT=second.");
  const auto& p2 = s2["contents"][0]["parts"];
  REQUIRE(p2.size() == 1);
  const std::string text = p2[0]["text"];
  CHECK(text.find("VERDICT=second") != std::string::npos);
  CHECK(text.find("\"open the drawer\"") != std::string::npos);
  CHECK(s2["generationConfig"]["responseMimeType"] == "text/x.enum");
  CHECK(s2["generationConfig"]["responseSchema"] ==
        nlohmann::json::parse(R"({"type":"STRING","enum":["first","second","no difference"]})"));
}

TEST_CASE(
    "the teacher's name carries model, stages, images and the prompt hash; a bad setup is "
    "refused") {
  auto o = options();
  gemini_teacher t(o);
  const std::string n = t.name();
  CHECK(n.find("model=gemini-2.5-flash") != std::string::npos);
  CHECK(n.find("prompts=" + o.prompts.hash()) != std::string::npos);
  CHECK(n.find(o.api_key) == std::string::npos);
  auto changed = o;
  changed.prompts.sections["stage2"] += " ";
  CHECK(changed.prompts.hash() != o.prompts.hash());
  // the conversation question is part of the settings only of a run that asks it, so a prompt
  // file that gains the section leaves the stores of text-stage-2 runs resumable
  auto edited = o;
  edited.prompts.sections["stage2.conversation"] += " (edited)";
  CHECK(edited.prompts.hash() == o.prompts.hash());
  CHECK(gemini_teacher(edited).name() == n);
  CHECK(edited.prompts.hash(true) != o.prompts.hash(true));
  edited.stage2 = plare::http::stage2_mode::conversation;
  CHECK(gemini_teacher(edited).name() != n);
  auto nokey = o;
  nokey.api_key.clear();
  CHECK_THROWS_AS(gemini_teacher{nokey}, plare::usage_error);
  auto query = o;
  query.base_url += "/?key=abc";
  CHECK_THROWS_AS(gemini_teacher{query}, plare::usage_error);
  CHECK_THROWS_AS(parse_prompt_templates("[description]\nx\n", "p.txt"), plare::data_error);
  CHECK_THROWS_AS(parse_prompt_templates("stray text\n[description]\nx\n", "p.txt"),
                  plare::data_error);
  CHECK(redact("key=abc123 and abc123", "abc123") == "key=[redacted] and [redacted]");
}

TEST_CASE("the composite: PLARE's size, offsets, borders, captions and margins") {
  std::vector<plare::rgb_image> frames{solid(200, 200, 90, 0, 0), solid(200, 200, 140, 0, 0),
                                       solid(200, 200, 190, 0, 0)};
  const auto c = plare::composite(frames);
  CHECK(c.width == 670);
  CHECK(c.height == 310);
  const plare::composite_layout L{200, 200, 3};
  CHECK(L.frame_x(0) == 15 + 10);
  CHECK(L.frame_x(1) == 15 + 220);
  CHECK(L.frame_x(2) == 15 + 430);
  CHECK(L.frame_y() == 15 + 30);
  for (int i = 0; i < 3; ++i) CHECK(plare::composite_frame(c, L, i).pixels == frames[i].pixels);
  auto px = [&](int x, int y) {
    const auto* p = c.at(x, y);
    return std::array<int, 3>{p[0], p[1], p[2]};
  };
  const std::array<int, 3> black{0, 0, 0}, white{255, 255, 255};
  CHECK(px(0, 0) == white);  // margin
  CHECK(px(669, 309) == white);
  CHECK(px(15, 15) == black);                              // outer frame, top-left
  CHECK(px(15 + 639, 15 + 100) == black);                  // right side
  CHECK(px(15 + 300, 15 + 271) == black);                  // bottom line (rows 270-272)
  CHECK(px(15 + 300, 15 + 275) == white);                  // below it
  CHECK(px(L.frame_x(1) - 1, L.frame_y() + 50) == black);  // frame border
  CHECK(px(L.frame_x(1) + 200, L.frame_y() + 50) == black);
  CHECK(px(L.frame_x(0) + 205, L.frame_y() + 50) == white);  // gap between frames
  // the caption: black pixels under each frame, inside the caption's box only
  for (int i = 0; i < 3; ++i) {
    int dark = 0;
    const auto size = plare::text_size("Timestep 0", 3);
    for (int y = L.caption_y(); y < L.caption_y() + size[1]; ++y)
      for (int x = L.caption_x(i); x < L.caption_x(i) + size[0]; ++x) dark += px(x, y) == black;
    CHECK(dark > 300);
  }
  CHECK_THROWS_AS(plare::composite({solid(200, 200, 1, 1, 1), solid(100, 200, 1, 1, 1)}),
                  plare::usage_error);
}

TEST_CASE("the bitmap font: distinct glyphs, an unknown character as a box") {
  plare::rgb_image a(12, 7, 255), b(12, 7, 255);
  plare::draw_text(a, 0, 0, "0", 1);
  plare::draw_text(b, 0, 0, "8", 1);
  CHECK(a.pixels != b.pixels);
  plare::rgb_image t(40, 10, 255);
  plare::draw_text(t, 0, 0, "Ti", 1);
  CHECK(t.at(2, 0)[0] == 0);  // the T's bar
  CHECK(t.at(2, 6)[0] == 0);  // its stem
  CHECK(t.at(0, 6)[0] == 255);
  CHECK(plare::text_size("Timestep 2", 3)[0] == (10 * 6 - 1) * 3);
}

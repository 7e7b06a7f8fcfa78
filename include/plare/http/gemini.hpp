// SPDX-License-Identifier: MIT
/// @file http/gemini.hpp
/// @brief `gemini_teacher`: PLARE's VLM teacher over Gemini's `generateContent` (v1beta REST),
///        an `AsyncTeacher` over `rendered_segment`s: `vlm_teacher` (vlm_teacher.hpp: the pair
///        flow, retries, throttle, parsing, cost) with `gemini_protocol`, the native wire format.
///
/// Per pair (algorithm.md D.3, vlm-api.md 1.9 option B):
/// 1. stage 1 sends both segments' images (one composite per segment as PLARE does, or the
///    frames as separate images, each after a caption) with the task description, and asks for
///    an analysis (free text);
/// 2. stage 2 sends that analysis as text only and asks for the label with enum-constrained
///    output: "first", "second" or "no difference" (the equal label); with
///    `stage2 = conversation` it re-sends the stage-1 turn, the model's turn exactly as received
///    (thought signatures included, vlm-api.md 1.4) and the question (option A).
/// `stages = 1` asks for the label directly with the images.
///
/// The API key goes only into the `x-goog-api-key` header: never into a URL, a message, a
/// stored record or a file (every text that leaves this teacher is passed through `redact`).
/// Failures are results, never labels: the HTTP status and the body (key removed) are kept. An
/// invalid key, a missing permission, an unknown model, a daily quota or `max_cost` stop the run
/// (`stop_reason()`), keeping every answer so far.
#pragma once

#include "plare/http/vlm_teacher.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// What a generateContent response says.
struct generate_answer {
  bool parsed = false;        ///< the body was a JSON object
  std::string text;           ///< the non-thought parts' text, concatenated
  std::string thoughts;       ///< thought summaries (parts with thought: true)
  std::string finish_reason;  ///< of candidates[0]
  std::string block_reason;   ///< promptFeedback.blockReason (no candidates)
  std::string model_version;
  std::int64_t prompt_tokens = -1, output_tokens = -1, thought_tokens = -1;
  nlohmann::json content;  ///< candidates[0].content as received (replayed in a conversation)
  bool has_text() const { return !text.empty(); }
};

/// Parses a 2xx generateContent body (vlm-api.md 1.5); never throws.
inline generate_answer parse_generate_response(const std::string& body) {
  generate_answer a;
  const auto j = nlohmann::json::parse(body, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return a;
  a.parsed = true;
  auto str = [](const nlohmann::json& o, const char* k) {
    return o.is_object() && o.contains(k) && o[k].is_string() ? o[k].get<std::string>()
                                                              : std::string();
  };
  auto num = [](const nlohmann::json& o, const char* k) -> std::int64_t {
    return o.is_object() && o.contains(k) && o[k].is_number_integer() ? o[k].get<std::int64_t>()
                                                                      : -1;
  };
  a.model_version = str(j, "modelVersion");
  if (j.contains("promptFeedback")) a.block_reason = str(j["promptFeedback"], "blockReason");
  if (j.contains("usageMetadata")) {
    const auto& u = j["usageMetadata"];
    a.prompt_tokens = num(u, "promptTokenCount");
    const auto cand = num(u, "candidatesTokenCount");
    a.thought_tokens = num(u, "thoughtsTokenCount");
    if (cand >= 0 || a.thought_tokens >= 0)
      a.output_tokens =
          std::max<std::int64_t>(cand, 0) + std::max<std::int64_t>(a.thought_tokens, 0);
  }
  if (j.contains("candidates") && j["candidates"].is_array() && !j["candidates"].empty()) {
    const auto& c = j["candidates"][0];
    a.finish_reason = str(c, "finishReason");
    if (c.is_object() && c.contains("content")) a.content = c["content"];
    if (c.is_object() && c.contains("content") && c["content"].is_object() &&
        c["content"].contains("parts") && c["content"]["parts"].is_array())
      for (const auto& p : c["content"]["parts"]) {
        const std::string t = str(p, "text");
        const bool thought = p.is_object() && p.contains("thought") && p["thought"].is_boolean() &&
                             p["thought"].get<bool>();
        (thought ? a.thoughts : a.text) += t;
      }
  }
  return a;
}

// ------------------------------------------------------------------------------------------
// the teacher

struct gemini_options {
  std::string base_url = "https://generativelanguage.googleapis.com";
  std::string model =
      "gemini-3.5-flash";  ///< a GA flash model (vlm-api.md 1.10); check with ListModels
  std::string api_key;     ///< sent only as the x-goog-api-key header
  prompt_templates prompts;
  int stages = 2;  ///< 2: analysis then label; 1: the label directly
  image_mode images = image_mode::composite;
  stage2_mode stage2 = stage2_mode::text;  ///< how stage 2 is asked (vlm-api.md 1.9 B or A)
  bool both_orders = false;                ///< ask (a, b) and (b, a); keep only agreeing labels
  /// < 0: by model family (0 for gemini-2.x, the API default 1.0 for gemini-3.x, vlm-api.md 1.2)
  double temperature = -1;
  /// thinking: -2 by family (2.5 flash/lite: off; 2.5 pro: 128; 3.x: level "low"), -1 dynamic,
  /// >= 0 a budget (2.x); `thinking_level` (3.x) overrides for 3.x models when set
  int thinking_budget = -2;
  std::string thinking_level;
  int max_output_tokens_analysis = 0;  ///< 0: by family (thinking counts against it)
  int max_output_tokens_label = 0;
  double price_in = 0;   ///< USD per million input tokens (for the estimate)
  double price_out = 0;  ///< USD per million output tokens (thinking included)
  double max_cost = 0;   ///< > 0: stop before the estimated spend would exceed this
  /// Write every image exactly as sent (PNG) into this directory (empty: do not).
  std::filesystem::path dump_images;
  client_options http;
};

/// Gemini's native wire format for `vlm_teacher` (see vlm_teacher.hpp for the interface).
class gemini_protocol {
 public:
  using options_type = gemini_options;

  explicit gemini_protocol(const gemini_options& o) : o_(&o) {
    if (o.api_key.empty())
      throw usage_error("GEMINI_API_KEY",
                        "is not set: the Gemini teacher needs an API key in the environment");
    if (o.api_key.find_first_of("\r\n") != std::string::npos)
      throw usage_error("GEMINI_API_KEY", "contains a line break");
  }

  std::string name() const {
    const auto& o = *o_;
    return "gemini(model=" + o.model + ",stages=" + std::to_string(o.stages) +
           ",images=" + to_string(o.images) +
           ",prompts=" + o.prompts.hash(o.stage2 == stage2_mode::conversation) +
           ",temperature=" + temperature_text() + ",thinking=" + thinking_text() + ")";
  }
  nlohmann::json settings() const {
    const auto& o = *o_;
    return {{"model", o.model},
            {"stages", o.stages},
            {"images", to_string(o.images)},
            {"prompts_hash", o.prompts.hash(o.stage2 == stage2_mode::conversation)},
            {"prompts_file", o.prompts.source},
            {"temperature", temperature_text()},
            {"thinking", thinking_text()},
            {"task", o.prompts.at("description")}};
  }

  request make_request(std::string body) const {
    request r;
    r.url = o_->base_url + "/v1beta/models/" + o_->model + ":generateContent";
    r.headers = {"Content-Type: application/json", "x-goog-api-key: " + o_->api_key};
    r.body = std::move(body);
    return r;
  }

  nlohmann::json body(const prompt_content& c, bool label_stage) const {
    nlohmann::json parts = nlohmann::json::array();
    for (const auto& it : c.items) {
      if (it.is_image())
        parts.push_back({{"inlineData", {{"mimeType", "image/png"}, {"data", it.png_base64}}}});
      else
        parts.push_back({{"text", it.text}});
    }
    nlohmann::json b;
    if (c.system) b["systemInstruction"] = {{"parts", {{{"text", *c.system}}}}};
    b["contents"] = {{{"role", "user"}, {"parts", parts}}};
    b["generationConfig"] = generation_config(label_stage);
    b["safetySettings"] = safety_settings();
    return b;
  }
  /// Option A of vlm-api.md 1.9: the stage-1 turn, the model's content unchanged, the question.
  nlohmann::json conversation_body(const nlohmann::json& first, const vlm_answer& a,
                                   const std::string& question) const {
    nlohmann::json b = first;
    nlohmann::json turn =
        a.turn.is_object() ? a.turn : nlohmann::json{{"parts", {{{"text", a.text}}}}};
    turn["role"] = "model";
    b["contents"].push_back(std::move(turn));
    b["contents"].push_back({{"role", "user"}, {"parts", {{{"text", question}}}}});
    b["generationConfig"] = generation_config(true);
    return b;
  }

  vlm_answer parse(const std::string& body) const {
    const auto g = parse_generate_response(body);
    vlm_answer a;
    a.parsed = g.parsed;
    a.text = g.text;
    a.thoughts = g.thoughts;
    a.model_version = g.model_version;
    a.prompt_tokens = g.prompt_tokens;
    a.output_tokens = g.output_tokens;
    a.turn = g.content;
    if (!g.has_text())
      a.no_text = !g.block_reason.empty() ? "the prompt was blocked (" + g.block_reason + ")"
                  : g.finish_reason == "MAX_TOKENS"
                      ? "MAX_TOKENS without text (thinking used the output budget)"
                  : !g.finish_reason.empty() ? "no text (finishReason " + g.finish_reason + ")"
                                             : "no candidates";
    return a;
  }
  std::string error_text(const std::string& body) const {
    const auto e = parse_api_error(body);
    return e.json ? " " + e.status + ": " + e.message : std::string();
  }
  static double retry_hint(const response& r) { return parse_api_error(r.body).retry_delay; }
  static bool permanent(const response& r) {
    return r.status == 429 && is_daily_quota(parse_api_error(r.body));
  }

  /// Non-empty for an answer that means no later request can succeed either.
  std::string fatal_reason(const response& r) const {
    if (r.curl_code != 0) return {};
    const auto e = parse_api_error(r.body);
    bool bad_key = false;
    for (const auto& x : e.reasons) bad_key |= x == "API_KEY_INVALID";
    bad_key |= e.message.find("API key not valid") != std::string::npos ||
               e.message.find("API Key not found") != std::string::npos;
    if (r.status == 400 && bad_key)
      return "the Gemini API refused the key in GEMINI_API_KEY (HTTP 400 API_KEY_INVALID): set a "
             "valid key, then rerun "
             "with --retry-failed";
    if (r.status == 401 || r.status == 403)
      return "the Gemini API denied access (HTTP " + std::to_string(r.status) + " " + e.status +
             ": " + redact(e.message, o_->api_key) +
             "): check GEMINI_API_KEY and that the API is enabled, then rerun with --retry-failed";
    if (r.status == 404)
      return "model " + o_->model + " is not available (HTTP 404): choose another with --model";
    if (r.status == 429 && is_daily_quota(e)) {
      std::string q;
      for (const auto& x : e.quota_ids) q += (q.empty() ? "" : ", ") + x;
      return "the daily quota is used up (" + q +
             "): rerun the same command after the reset (midnight Pacific), or "
             "use another project's key or model";
    }
    return {};
  }

  /// The model exists and takes generateContent (models.get: one cheap call, no tokens), so a
  /// retired model or a bad key fails before any pair is asked.
  /// @throws usage_error naming --model or GEMINI_API_KEY, plare::error for other failures.
  void check_model(const std::function<response(request)>& send) const {
    request r;
    r.method = "GET";
    r.url = o_->base_url + "/v1beta/models/" + o_->model;
    r.headers = {"x-goog-api-key: " + o_->api_key};
    const response res = send(std::move(r));
    if (res.ok()) {
      const auto j = nlohmann::json::parse(res.body, nullptr, false);
      if (j.is_object() && j.contains("supportedGenerationMethods") &&
          j["supportedGenerationMethods"].is_array()) {
        bool gen = false;
        for (const auto& m : j["supportedGenerationMethods"])
          gen |= m.is_string() && m.get<std::string>() == "generateContent";
        if (!gen) throw usage_error("model", o_->model + " does not support generateContent");
      }
      return;
    }
    const std::string why = fatal_reason(res);
    if (res.status == 404)
      throw usage_error("model", o_->model + " is not available (HTTP 404): " +
                                     redact(parse_api_error(res.body).message, o_->api_key) +
                                     " Pick a current model (see the README) with --model");
    if (!why.empty()) throw usage_error("GEMINI_API_KEY", why);
    const std::string body = res.body.size() <= 2000 ? res.body : res.body.substr(0, 2000) + "...";
    throw error("plare: the Gemini model check failed: " + res.describe() + ": " +
                redact(body, o_->api_key));
  }

 private:
  bool is_v3() const { return o_->model.rfind("gemini-3", 0) == 0; }
  std::string temperature_text() const {
    if (o_->temperature >= 0) return std::to_string(o_->temperature);
    return is_v3() ? "default" : "0";
  }
  std::string thinking_text() const {
    const auto& o = *o_;
    if (is_v3())
      return !o.thinking_level.empty()
                 ? o.thinking_level
                 : (o.thinking_budget >= -1 ? "budget " + std::to_string(o.thinking_budget)
                                            : "low");
    if (o.thinking_budget >= -1) return "budget " + std::to_string(o.thinking_budget);
    if (o.model.rfind("gemini-2.5-pro", 0) == 0) return "budget 128";
    if (o.model.rfind("gemini-2.5", 0) == 0) return "budget 0";
    return "none";
  }
  nlohmann::json generation_config(bool label_stage) const {
    const auto& o = *o_;
    nlohmann::json g;
    if (o.temperature >= 0)
      g["temperature"] = o.temperature;
    else if (!is_v3())
      g["temperature"] = 0.0;
    g["candidateCount"] = 1;
    int max_out = label_stage ? o.max_output_tokens_label : o.max_output_tokens_analysis;
    if (max_out <= 0) max_out = label_stage ? (is_v3() ? 1024 : 256) : (is_v3() ? 4096 : 2048);
    g["maxOutputTokens"] = max_out;
    const std::string t = thinking_text();
    if (t.rfind("budget ", 0) == 0)
      g["thinkingConfig"] = {{"thinkingBudget", std::stoi(t.substr(7))}};
    else if (t != "none") {
      std::string level = t;
      for (auto& c : level) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      g["thinkingConfig"] = {{"thinkingLevel", level}};
    }
    if (label_stage) {
      g["responseMimeType"] = "text/x.enum";
      g["responseSchema"] = {{"type", "STRING"}, {"enum", {"first", "second", "no difference"}}};
    }
    return g;
  }
  static nlohmann::json safety_settings() {
    nlohmann::json s = nlohmann::json::array();
    for (const char* c : {"HARM_CATEGORY_HARASSMENT", "HARM_CATEGORY_HATE_SPEECH",
                          "HARM_CATEGORY_SEXUALLY_EXPLICIT", "HARM_CATEGORY_DANGEROUS_CONTENT"})
      s.push_back({{"category", c}, {"threshold", "BLOCK_NONE"}});
    return s;
  }

  const gemini_options* o_;
};

/// The Gemini teacher (see the file comment).
using gemini_teacher = vlm_teacher<gemini_protocol>;
/// Its running totals.
using gemini_usage = vlm_usage;

}  // namespace http
PLARE_END_NAMESPACE

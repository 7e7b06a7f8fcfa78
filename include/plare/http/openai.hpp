// SPDX-License-Identifier: MIT
/// @file http/openai.hpp
/// @brief `openai_teacher`: the VLM teacher over the OpenAI-compatible `chat/completions` API
///        (vlm-api.md 2), for local VLM servers (llama.cpp's llama-server, vLLM, Ollama's `/v1`)
///        and Gemini's OpenAI-compatible endpoint (vlm-api.md 1.12): `vlm_teacher`
///        (vlm_teacher.hpp: the pair flow, retries, throttle, parsing, cost, both orders) with
///        `openai_protocol`, the request and response shapes of chat/completions.
///
/// - `base_url` is the API root that `/chat/completions` is appended to: `http://HOST:8080/v1`
///   (llama.cpp), `http://HOST:8000/v1` (vLLM), `http://HOST:11434/v1` (Ollama),
///   `https://generativelanguage.googleapis.com/v1beta/openai` (Gemini).
/// - Images are `image_url` parts with `data:image/png;base64,` URLs, several per message, each
///   after its caption as the native teacher sends them.
/// - The label stages ask for `{"label": "first" | "second" | "no difference"}` through
///   `response_format` (a JSON schema; `json_object` or none for servers without it); the
///   answer is parsed leniently either way (JSON, a bare word, `<think>` blocks, the last line).
/// - A server that rejects `response_format` (a 400 or 422 naming it or `json_schema`, as
///   OpenAI, vLLM and older llama.cpp servers answer) gets the same request once more without
///   it, and no later request of the run carries it: the labels are then parsed leniently from
///   plain text. `format_fallback()` says so (the program prints it in the run's summary).
/// - The key (OPENAI_API_KEY) goes only into the `Authorization: Bearer` header; with no key no
///   header is sent (a local server started without `--api-key`).
/// Errors are read in the OpenAI shape (`{"error":{"message","type","code"}}`), vLLM's
/// top-level `message`, and Google's envelope, array-wrapped or not (Gemini's endpoint).
#pragma once

#include "plare/http/vlm_teacher.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

struct openai_options {
  std::string base_url = "http://127.0.0.1:8080/v1";  ///< llama-server's default address
  std::string model;                                  ///< the served model id (required)
  std::string api_key;  ///< sent only as `Authorization: Bearer`; empty: no header
  prompt_templates prompts;
  int stages = 2;
  image_mode images = image_mode::composite;
  stage2_mode stage2 = stage2_mode::text;
  bool both_orders = false;
  double temperature = 0;          ///< < 0: not sent (the server's default)
  int max_tokens_analysis = 2048;  ///< <= 0: not sent
  int max_tokens_label = 256;
  /// How the label is constrained: "json_schema" (OpenAI, vLLM, llama.cpp, Gemini),
  /// "json_object" (JSON mode only) or "none" (plain text, parsed leniently).
  std::string response_format = "json_schema";
  std::string reasoning_effort;  ///< sent when set (none, minimal, low, medium, high)
  std::string image_detail;      ///< the image parts' `detail` when set (auto, low, high)
  double price_in = 0, price_out = 0, max_cost = 0;  ///< as gemini_options (0 for a local server)
  std::filesystem::path dump_images;
  client_options http;
};

/// What an OpenAI-compatible error body says (OpenAI, llama.cpp, vLLM or Google shapes).
struct openai_error {
  bool json = false;
  std::string message, type, code;  ///< `code` as text ("invalid_api_key", "429", ...)
};

inline openai_error parse_openai_error(const std::string& body) {
  openai_error e;
  auto j = nlohmann::json::parse(body, nullptr, false);
  if (j.is_array() && j.size() == 1) j = j[0];
  if (j.is_discarded() || !j.is_object()) return e;
  const nlohmann::json* err = j.contains("error") && j["error"].is_object() ? &j["error"]
                              : j.contains("message")                       ? &j
                                                                            : nullptr;
  if (!err) return e;
  e.json = true;
  auto text = [](const nlohmann::json& o, const char* k) {
    if (!o.contains(k)) return std::string();
    if (o[k].is_string()) return o[k].get<std::string>();
    if (o[k].is_number_integer()) return std::to_string(o[k].get<long long>());
    return std::string();
  };
  e.message = text(*err, "message");
  e.type = text(*err, "type");
  if (e.type.empty()) e.type = text(*err, "status");  // Google's envelope
  e.code = text(*err, "code");
  return e;
}

/// True for an answer that rejects the request's `response_format` (the server does not do
/// constrained output): HTTP 400, 422 or 501 whose error names `response_format` (OpenAI's
/// `param`), or whose text mentions response_format, json_schema or structured output.
inline bool rejects_response_format(const response& r) {
  if (r.curl_code != 0 || (r.status != 400 && r.status != 422 && r.status != 501)) return false;
  const auto j = nlohmann::json::parse(r.body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object() &&
      j["error"].value("param", nlohmann::json()) == "response_format")
    return true;
  const auto e = parse_openai_error(r.body);
  std::string text =
      e.json ? e.message : r.body;  // a non-JSON body (a proxy, FastAPI's detail) as it is
  if (!e.json && j.is_object()) text = j.dump();
  for (auto& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (const char* k : {"response_format", "response format", "json_schema", "structured output"})
    if (text.find(k) != std::string::npos) return true;
  return false;
}

/// The chat/completions wire format for `vlm_teacher` (see vlm_teacher.hpp for the interface).
class openai_protocol {
 public:
  using options_type = openai_options;

  explicit openai_protocol(const openai_options& o) : o_(&o) {
    if (o.model.empty()) throw usage_error("model", "is empty: give the served model id (--model)");
    if (o.api_key.find_first_of("\r\n") != std::string::npos)
      throw usage_error("OPENAI_API_KEY", "contains a line break");
    if (o.response_format != "json_schema" && o.response_format != "json_object" &&
        o.response_format != "none")
      throw usage_error("response-format",
                        "'" + o.response_format + "' is not json_schema, json_object or none");
    if (!o.image_detail.empty() && o.image_detail != "auto" && o.image_detail != "low" &&
        o.image_detail != "high")
      throw usage_error("image-detail", "'" + o.image_detail + "' is not auto, low or high");
  }

  std::string name() const {
    const auto& o = *o_;
    std::string n = "openai(model=" + o.model + ",stages=" + std::to_string(o.stages) +
                    ",images=" + to_string(o.images) +
                    ",prompts=" + o.prompts.hash(o.stage2 == stage2_mode::conversation) +
                    ",temperature=" + temperature_text() + ",format=" + o.response_format;
    if (!o.reasoning_effort.empty()) n += ",reasoning=" + o.reasoning_effort;
    if (!o.image_detail.empty()) n += ",detail=" + o.image_detail;
    return n + ")";
  }
  nlohmann::json settings() const {
    const auto& o = *o_;
    nlohmann::json j = {{"api", "openai-compatible"},
                        {"model", o.model},
                        {"stages", o.stages},
                        {"images", to_string(o.images)},
                        {"prompts_hash", o.prompts.hash(o.stage2 == stage2_mode::conversation)},
                        {"prompts_file", o.prompts.source},
                        {"temperature", temperature_text()},
                        {"response_format", o.response_format},
                        {"max_tokens", {o.max_tokens_analysis, o.max_tokens_label}},
                        {"task", o.prompts.at("description")}};
    if (!o.reasoning_effort.empty()) j["reasoning_effort"] = o.reasoning_effort;
    if (!o.image_detail.empty()) j["image_detail"] = o.image_detail;
    return j;
  }

  request make_request(std::string body) const {
    request r;
    r.url = o_->base_url + "/chat/completions";
    r.headers = {"Content-Type: application/json"};
    if (!o_->api_key.empty()) r.headers.push_back("Authorization: Bearer " + o_->api_key);
    r.body = std::move(body);
    return r;
  }

  nlohmann::json body(const prompt_content& c, bool label_stage) const {
    nlohmann::json messages = nlohmann::json::array();
    if (c.system) messages.push_back({{"role", "system"}, {"content", *c.system}});
    bool images = false;
    for (const auto& it : c.items) images |= it.is_image();
    if (images) {
      nlohmann::json parts = nlohmann::json::array();
      for (const auto& it : c.items) {
        if (!it.is_image()) {
          parts.push_back({{"type", "text"}, {"text", it.text}});
          continue;
        }
        nlohmann::json url = {{"url", "data:image/png;base64," + it.png_base64}};
        if (!o_->image_detail.empty()) url["detail"] = o_->image_detail;
        parts.push_back({{"type", "image_url"}, {"image_url", std::move(url)}});
      }
      messages.push_back({{"role", "user"}, {"content", std::move(parts)}});
    } else {
      std::string text;
      for (const auto& it : c.items) text += (text.empty() ? "" : "\n\n") + it.text;
      messages.push_back({{"role", "user"}, {"content", text}});
    }
    nlohmann::json b = {{"model", o_->model}, {"messages", std::move(messages)}};
    configure(b, label_stage);
    return b;
  }
  /// Option A of vlm-api.md 1.9 in chat form: the stage-1 messages, the analysis as the
  /// assistant's turn (its text; reasoning is not sent back), the question.
  nlohmann::json conversation_body(const nlohmann::json& first, const vlm_answer& a,
                                   const std::string& question) const {
    nlohmann::json b = first;
    b["messages"].push_back({{"role", "assistant"}, {"content", a.text}});
    b["messages"].push_back({{"role", "user"}, {"content", question}});
    configure(b, true);
    return b;
  }

  /// The body without `response_format` when the server rejected it (`rejects_response_format`),
  /// remembering that for the run; nullopt for any other failure. `vlm_teacher` resends the
  /// request once with this body.
  std::optional<std::string> retry_body(const response& r, const std::string& body) const {
    if (o_->response_format == "none" || !rejects_response_format(r)) return std::nullopt;
    auto j = nlohmann::json::parse(body, nullptr, false);
    if (!j.is_object() || !j.contains("response_format")) return std::nullopt;
    j.erase("response_format");
    {
      std::lock_guard lk(fallback_->m);
      if (fallback_->why.empty()) {
        const auto e = parse_openai_error(r.body);
        std::string msg = e.json ? e.message : r.body.substr(0, 300);
        fallback_->why = "the server rejected response_format " + o_->response_format + " (HTTP " +
                         std::to_string(r.status) +
                         (msg.empty() ? std::string() : ": " + redact(msg, o_->api_key)) +
                         "); the labels were asked without it and parsed from plain text";
      }
    }
    fallback_->dropped.store(true);
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }
  /// Why the run asks without `response_format` (the server's rejection), or empty.
  std::string format_fallback() const {
    std::lock_guard lk(fallback_->m);
    return fallback_->why;
  }

  /// Parses a 2xx chat.completion body (vlm-api.md 2.2); never throws.
  vlm_answer parse(const std::string& body) const {
    vlm_answer a;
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
    a.model_version = str(j, "model");
    if (j.contains("usage")) {
      a.prompt_tokens = num(j["usage"], "prompt_tokens");
      a.output_tokens = num(j["usage"], "completion_tokens");
    }
    if (!j.contains("choices") || !j["choices"].is_array() || j["choices"].empty()) {
      a.no_text = "no choices";
      return a;
    }
    const auto& c = j["choices"][0];
    const std::string finish = str(c, "finish_reason");
    const nlohmann::json msg = c.is_object() && c.contains("message") && c["message"].is_object()
                                   ? c["message"]
                                   : nlohmann::json::object();
    a.turn = msg;
    if (msg.contains("content")) {
      const auto& content = msg["content"];
      if (content.is_string())
        a.text = content.get<std::string>();
      else if (content.is_array())  // some servers answer with typed parts
        for (const auto& p : content)
          if (p.is_object() && p.value("type", std::string()) == "text") a.text += str(p, "text");
    }
    for (const char* k : {"reasoning_content", "reasoning"}) a.thoughts += str(msg, k);
    // a <think> block left inside the content (some templates) is reasoning, not the answer
    for (std::size_t b; (b = a.text.find("<think>")) != std::string::npos;) {
      const auto e = a.text.find("</think>", b);
      const auto end = e == std::string::npos ? std::string::npos : e + 8;
      a.thoughts += a.text.substr(b, end == std::string::npos ? std::string::npos : end - b);
      a.text.erase(b, end == std::string::npos ? std::string::npos : end - b);
    }
    if (a.text.find_first_not_of(" \t\r\n") == std::string::npos) a.text.clear();
    if (a.text.empty()) {
      const std::string refusal = str(msg, "refusal");
      a.no_text =
          !refusal.empty() ? "the model refused (" + refusal.substr(0, 200) + ")"
          : finish == "length"
              ? "finish_reason length without text (max_tokens too small, or reasoning used it)"
          : finish == "content_filter"
              ? "blocked by the content filter (finish_reason content_filter)"
          : !finish.empty() ? "no text (finish_reason " + finish + ")"
                            : "no text";
    }
    return a;
  }
  std::string error_text(const std::string& body) const {
    const auto e = parse_openai_error(body);
    if (!e.json) return {};
    return " " + (e.type.empty() ? std::string("error") : e.type) +
           (e.code.empty() || e.code == e.type ? "" : " (" + e.code + ")") + ": " + e.message;
  }
  /// Google's RetryInfo on Gemini's endpoint; `Retry-After` (what OpenAI-compatible servers
  /// send) the client honours itself.
  static double retry_hint(const response& r) { return parse_api_error(r.body).retry_delay; }
  /// A used-up quota: OpenAI's `insufficient_quota` or Google's daily quota.
  static bool permanent(const response& r) {
    if (r.status != 429) return false;
    return parse_openai_error(r.body).code == "insufficient_quota" ||
           is_daily_quota(parse_api_error(r.body));
  }

  /// Non-empty for an answer that means no later request can succeed either.
  std::string fatal_reason(const response& r) const {
    if (r.curl_code != 0) return {};
    const auto e = parse_openai_error(r.body);
    const auto g = parse_api_error(r.body);
    bool bad_key = false;
    for (const auto& x : g.reasons) bad_key |= x == "API_KEY_INVALID";
    bad_key |= e.code == "invalid_api_key";
    const std::string msg = redact(e.message, o_->api_key);
    if (r.status == 401 || r.status == 403 || (r.status == 400 && bad_key))
      return "the server at " + o_->base_url + " refused the key (HTTP " +
             std::to_string(r.status) + ": " + msg +
             "): " + (o_->api_key.empty() ? "set OPENAI_API_KEY" : "check OPENAI_API_KEY") +
             ", then rerun with --retry-failed";
    if (r.status == 404)
      return "model " + o_->model + " or " + o_->base_url +
             "/chat/completions is not available (HTTP 404: " + msg +
             "): check --model and --base-url";
    if (permanent(r))
      return "the quota is used up (HTTP 429: " + msg +
             "): rerun the same command once it is restored";
    return {};
  }

  /// The server lists the model (`GET {base}/models`: one cheap call, no tokens), so a bad key,
  /// a wrong base URL or a model the server does not serve fails before any pair is asked. A
  /// server without the list (HTTP 404 there) is accepted.
  /// @throws usage_error naming --model, --base-url or OPENAI_API_KEY; plare::error otherwise.
  void check_model(const std::function<response(request)>& send) const {
    request r;
    r.method = "GET";
    r.url = o_->base_url + "/models";
    if (!o_->api_key.empty()) r.headers.push_back("Authorization: Bearer " + o_->api_key);
    const response res = send(std::move(r));
    if (res.ok()) {
      const auto j = nlohmann::json::parse(res.body, nullptr, false);
      if (!j.is_object() || !j.contains("data") || !j["data"].is_array()) return;
      std::string ids;
      for (const auto& m : j["data"]) {
        const std::string id = m.is_object() && m.contains("id") && m["id"].is_string()
                                   ? m["id"].get<std::string>()
                                   : "";
        if (id == o_->model || id == "models/" + o_->model) return;
        if (ids.size() < 300) ids += (ids.empty() ? "" : ", ") + id;
      }
      throw usage_error("model", o_->model + " is not among the models " + o_->base_url +
                                     " serves (" + ids + "): pass one with --model");
    }
    if (res.curl_code == 0 && res.status == 404) return;
    if (res.curl_code == 0 && (res.status == 401 || res.status == 403 || res.status == 400))
      throw usage_error("OPENAI_API_KEY", fatal_reason(res).empty()
                                              ? "the server refused the model list (HTTP " +
                                                    std::to_string(res.status) + ")"
                                              : fatal_reason(res));
    const std::string body = res.body.size() <= 2000 ? res.body : res.body.substr(0, 2000) + "...";
    throw usage_error("base-url",
                      "the model check at " + o_->base_url + "/models failed: " + res.describe() +
                          (body.empty() ? std::string() : ": " + redact(body, o_->api_key)));
  }

 private:
  std::string temperature_text() const {
    return o_->temperature >= 0 ? std::to_string(o_->temperature) : "default";
  }

  void configure(nlohmann::json& b, bool label_stage) const {
    const auto& o = *o_;
    if (o.temperature >= 0) b["temperature"] = o.temperature;
    const int max_tokens = label_stage ? o.max_tokens_label : o.max_tokens_analysis;
    if (max_tokens > 0)
      b["max_tokens"] = max_tokens;
    else
      b.erase("max_tokens");
    if (!o.reasoning_effort.empty()) b["reasoning_effort"] = o.reasoning_effort;
    b.erase("response_format");
    if (!label_stage || o.response_format == "none" || fallback_->dropped.load()) return;
    if (o.response_format == "json_object") {
      b["response_format"] = {{"type", "json_object"}};
      return;
    }
    b["response_format"] = {
        {"type", "json_schema"},
        {"json_schema",
         {{"name", "label"},
          {"strict", true},
          {"schema",
           {{"type", "object"},
            {"properties",
             {{"label", {{"type", "string"}, {"enum", {"first", "second", "no difference"}}}}}},
            {"required", {"label"}},
            {"additionalProperties", false}}}}}};
  }

  /// The response_format fallback, shared by copies of the protocol (one per run).
  struct fallback_state {
    std::atomic<bool> dropped{false};
    mutable std::mutex m;
    std::string why;
  };
  const openai_options* o_;
  std::shared_ptr<fallback_state> fallback_ = std::make_shared<fallback_state>();
};

/// The OpenAI-compatible teacher (see the file comment).
using openai_teacher = vlm_teacher<openai_protocol>;

}  // namespace http
PLARE_END_NAMESPACE

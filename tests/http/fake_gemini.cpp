// SPDX-License-Identifier: MIT
// The loopback fake VLM server of fake_gemini.hpp: its handlers, compiled once (the
// plare_fake_gemini library of tests/http/CMakeLists.txt).
#include "fake_gemini.hpp"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <plare/core/image.hpp>
#include <plare/http/base64.hpp>
#include <plare/image/png.hpp>
#include <plare/vision/composite.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace plare_test {

namespace {

struct in_flight_guard {
  std::atomic<int>& n;
  std::atomic<int>& max;
  explicit in_flight_guard(std::atomic<int>& a, std::atomic<int>& m) : n(a), max(m) {
    const int v = ++n;
    int cur = max.load();
    while (v > cur && !max.compare_exchange_weak(cur, v)) {
    }
  }
  ~in_flight_guard() { --n; }
};

void error_body(httplib::Response& r, int code, const std::string& status,
                const std::string& message, nlohmann::json details = nlohmann::json()) {
  nlohmann::json e = {{"error", {{"code", code}, {"message", message}, {"status", status}}}};
  if (!details.is_null()) e["error"]["details"] = details;
  r.status = code;
  r.set_content(e.dump(2), "application/json; charset=UTF-8");
}

// field-name sets, camelCase and snake_case (proto3 JSON accepts both)
bool known(const std::string& k, std::initializer_list<const char*> names) {
  for (auto* n : names)
    if (k == n) return true;
  return false;
}

void unknown(httplib::Response& r, const std::string& name, const std::string& where) {
  error_body(
      r, 400, "INVALID_ARGUMENT",
      "Invalid JSON payload received. Unknown name \"" + name + "\"" +
          (where.empty() ? "" : " at '" + where + "'") + ": Cannot find field.",
      nlohmann::json::array(
          {{{"@type", "type.googleapis.com/google.rpc.BadRequest"},
            {"fieldViolations",
             nlohmann::json::array(
                 {{{"field", where}, {"description", "Unknown name \"" + name + "\""}}})}}}));
}

void invalid(httplib::Response& r, const std::string& m) {
  error_body(r, 400, "INVALID_ARGUMENT", m);
}

/// An error in the endpoint's shape: OpenAI's object, or Google's envelope in an array.
void chat_error(httplib::Response& r, bool compat, int code, const std::string& message,
                const std::string& type, const std::string& oa_code,
                const std::string& status = "INVALID_ARGUMENT",
                nlohmann::json details = nlohmann::json()) {
  nlohmann::json e;
  if (compat) {
    e = {{"error", {{"code", code}, {"message", message}, {"status", status}}}};
    if (!details.is_null()) e["error"]["details"] = details;
    e = nlohmann::json::array({e});
  } else {
    e = {{"error",
          {{"message", message},
           {"type", type},
           {"param", nullptr},
           {"code", oa_code.empty() ? nlohmann::json() : nlohmann::json(oa_code)}}}};
  }
  r.status = code;
  r.set_content(e.dump(2), "application/json");
}

}  // namespace

const char* fault_name(fault f) {
  switch (f) {
    case fault::none:
      return "none";
    case fault::rate_limit:
      return "429";
    case fault::daily_quota:
      return "429-per-day";
    case fault::internal:
      return "500";
    case fault::overloaded:
      return "503";
    case fault::deadline:
      return "504";
    case fault::html_502:
      return "502-html";
    case fault::truncated:
      return "truncated";
    case fault::dropped:
      return "dropped";
    case fault::slow:
      return "slow";
    case fault::malformed_200:
      return "malformed-200";
    case fault::blocked:
      return "blocked";
    case fault::max_tokens:
      return "max-tokens";
    case fault::safety_finish:
      return "safety";
    case fault::retry_after_503:
      return "503-retry-after";
  }
  return "?";
}

const std::vector<fault>& retryable_faults() {
  static const std::vector<fault> v{fault::rate_limit, fault::internal, fault::overloaded,
                                    fault::deadline,   fault::html_502, fault::truncated,
                                    fault::dropped,    fault::slow,     fault::retry_after_503};
  return v;
}

struct fake_gemini::job {
  std::string name, display_name, model;
  std::vector<nlohmann::json> items;  // {"request": ..., "metadata": ...}
  std::chrono::steady_clock::time_point created;
  std::string create_time;
  int index = 0;
  std::string outcome;
  nlohmann::json output;  // the inline responses, made once
  bool answered = false;
};

fake_gemini::fake_gemini(int threads) : svr_(std::make_unique<httplib::Server>()) {
  svr_->new_task_queue = [threads] {
    return new httplib::ThreadPool(static_cast<size_t>(threads));
  };
  svr_->set_keep_alive_timeout(1);
  svr_->set_keep_alive_max_count(1000);
  svr_->set_read_timeout(10);
  svr_->set_write_timeout(10);
  svr_->Post(R"(/v1beta/models/([A-Za-z0-9._-]+):generateContent)",
             [this](const httplib::Request& q, httplib::Response& r) { generate(q, r); });
  svr_->Get(R"(/v1beta/models/([A-Za-z0-9._-]+))",
            [this](const httplib::Request& q, httplib::Response& r) { get_model(q, r); });
  svr_->Post(R"(/v1beta/models/([A-Za-z0-9._-]+):batchGenerateContent)",
             [this](const httplib::Request& q, httplib::Response& r) { batch_create(q, r); });
  svr_->Get(R"(/v1beta/batches/([A-Za-z0-9_-]+))",
            [this](const httplib::Request& q, httplib::Response& r) { batch_get(q, r); });
  svr_->Get("/v1beta/batches",
            [this](const httplib::Request& q, httplib::Response& r) { batch_list(q, r); });
  svr_->Post("/v1/chat/completions",
             [this](const httplib::Request& q, httplib::Response& r) { chat(q, r, false); });
  svr_->Post("/v1beta/openai/chat/completions",
             [this](const httplib::Request& q, httplib::Response& r) { chat(q, r, true); });
  svr_->Get("/v1/models",
            [this](const httplib::Request& q, httplib::Response& r) { list_models(q, r, false); });
  svr_->Get("/v1beta/openai/models",
            [this](const httplib::Request& q, httplib::Response& r) { list_models(q, r, true); });
  svr_->set_error_handler([](const httplib::Request&, httplib::Response& r) {
    if (r.body.empty())
      error_body(r, 404, "NOT_FOUND", "The requested URL was not found on this server.");
  });
}

fake_gemini::~fake_gemini() { stop(); }

/// How long an idle keep-alive connection is kept (before start; default 1 s).
void fake_gemini::keep_alive_seconds(int s) { svr_->set_keep_alive_timeout(s); }

void fake_gemini::start() {
  port_ = svr_->bind_to_any_port("127.0.0.1");
  if (port_ <= 0) throw std::runtime_error("fake_gemini: cannot bind");
  thread_ = std::thread([this] { svr_->listen_after_bind(); });
  while (!svr_->is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void fake_gemini::stop() {
  if (thread_.joinable()) {
    svr_->stop();
    thread_.join();
  }
}

std::string fake_gemini::base_url() const { return "http://127.0.0.1:" + std::to_string(port_); }

// --- observations (thread-safe copies)
std::vector<fake_gemini::recorded> fake_gemini::requests() const {
  std::lock_guard lk(m_);
  return log_;
}

std::vector<std::string> fake_gemini::problems() const {
  std::lock_guard lk(m_);
  return problems_;
}

/// Batch jobs created, and polls (GET of one job) answered.
int fake_gemini::batch_creates() const {
  std::lock_guard lk(bm_);
  return static_cast<int>(jobs_.size());
}

int fake_gemini::batch_polls() const {
  std::lock_guard lk(bm_);
  return batch_polls_;
}

/// The keys of the `index`-th job's requests, in order.
std::vector<std::string> fake_gemini::batch_keys(int index) const {
  std::lock_guard lk(bm_);
  std::vector<std::string> k;
  if (index >= 0 && index < static_cast<int>(jobs_.size()))
    for (const auto& it : jobs_[static_cast<std::size_t>(index)].items)
      k.push_back(it.value("metadata", nlohmann::json::object()).value("key", ""));
  return k;
}

/// Requests refused for their response_format (`reject_response_format`).
int fake_gemini::format_rejections() const {
  std::lock_guard lk(m_);
  return format_rejections_;
}

std::map<fault, int> fake_gemini::fault_counts() const {
  std::lock_guard lk(m_);
  return fault_counts_;
}

/// Request bodies (stage 1 with images, or stage 2) answered successfully more than once.
int fake_gemini::answered_twice() const {
  std::lock_guard lk(m_);
  int n = 0;
  for (const auto& [b, c] : delivered_) n += c > 1;
  return n;
}

int fake_gemini::delivered(const std::string& body) const {
  std::lock_guard lk(m_);
  auto it = delivered_.find(std::hash<std::string>{}(body));
  return it == delivered_.end() ? 0 : it->second;
}

std::size_t fake_gemini::distinct_delivered() const {
  std::lock_guard lk(m_);
  return delivered_.size();
}

void fake_gemini::reset_counts() {
  std::lock_guard lk(m_);
  delivered_.clear();
  arrivals_.clear();
  log_.clear();
  fault_counts_.clear();
  format_rejections_ = 0;
}

/// Auth as the real API checks it: header or ?key=; none -> 403; wrong -> 400 API_KEY_INVALID.
bool fake_gemini::auth(const httplib::Request& q, httplib::Response& r) {
  const std::string h = q.get_header_value("x-goog-api-key");
  const std::string p = q.has_param("key") ? q.get_param_value("key") : std::string();
  if (h.empty() && p.empty()) {
    error_body(r, 403, "PERMISSION_DENIED",
               "Method doesn't allow unregistered callers (callers without established "
               "identity). Please use API Key or "
               "other form of API consumer identity to call this API.");
    return false;
  }
  if ((h.empty() ? p : h) != key) {
    error_body(r, 400, "INVALID_ARGUMENT", "API key not valid. Please pass a valid API key.",
               {{{"@type", "type.googleapis.com/google.rpc.ErrorInfo"},
                 {"reason", "API_KEY_INVALID"},
                 {"domain", "googleapis.com"},
                 {"metadata", {{"service", "generativelanguage.googleapis.com"}}}}});
    return false;
  }
  return true;
}

bool fake_gemini::model_known(const std::string& m, httplib::Response& r, const char* method) {
  if (models.count(m)) return true;
  error_body(
      r, 404, "NOT_FOUND",
      "models/" + m + " is not found for API version v1beta, or is not supported for " + method +
          ". Call ListModels to see the list of available models and their supported methods.");
  return false;
}

void fake_gemini::get_model(const httplib::Request& q, httplib::Response& r) {
  record(q, false, fault::none);
  if (!auth(q, r) || !model_known(q.matches[1], r, "get")) return;
  nlohmann::json j = {{"name", "models/" + std::string(q.matches[1])},
                      {"supportedGenerationMethods", {"generateContent", "countTokens"}},
                      {"inputTokenLimit", 1048576},
                      {"outputTokenLimit", 65536}};
  r.set_content(j.dump(2), "application/json; charset=UTF-8");
}

void fake_gemini::record(const httplib::Request& q, bool images, fault f) {
  std::lock_guard lk(m_);
  const std::string auth = q.get_header_value("Authorization");
  log_.push_back({q.method, q.path, q.get_header_value("x-goog-api-key"),
                  q.has_param("key") ? q.get_param_value("key") : std::string(), q.body,
                  auth.rfind("Bearer ", 0) == 0 ? auth.substr(7) : std::string(), images, f});
  if (f != fault::none) ++fault_counts_[f];
}

void fake_gemini::problem(const std::string& p) {
  std::lock_guard lk(m_);
  problems_.push_back(p);
}

/// Validates the body; on success fills the decoded images (in order) and the text parts.
bool fake_gemini::validate(const nlohmann::json& j, httplib::Response& r,
                           std::vector<plare::rgb_image>& images, std::vector<std::string>& texts,
                           bool& enum_output, std::vector<std::string>& enum_values) {
  if (!j.is_object())
    return invalid(r, "Invalid JSON payload received. Expected an object."), false;
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known(it.key(), {"contents", "systemInstruction", "system_instruction", "generationConfig",
                          "generation_config", "safetySettings", "safety_settings", "tools",
                          "toolConfig", "tool_config", "cachedContent", "cached_content"}))
      return unknown(r, it.key(), ""), false;
  if (!j.contains("contents") || !j["contents"].is_array() || j["contents"].empty())
    return invalid(r, "* GenerateContentRequest.contents: contents is not specified\n"), false;
  for (std::size_t c = 0; c < j["contents"].size(); ++c) {
    const auto& content = j["contents"][c];
    for (auto it = content.begin(); it != content.end(); ++it)
      if (!known(it.key(), {"role", "parts"}))
        return unknown(r, it.key(), "contents[" + std::to_string(c) + "]"), false;
    if (content.contains("role") && content["role"] != "user" && content["role"] != "model")
      return invalid(r, "Please use a valid role: user, model."), false;
    if (!content.contains("parts") || !content["parts"].is_array() || content["parts"].empty())
      return invalid(r, "* GenerateContentRequest.contents[" + std::to_string(c) +
                            "].parts: contents.parts must not be empty.\n"),
             false;
    for (std::size_t p = 0; p < content["parts"].size(); ++p) {
      const auto& part = content["parts"][p];
      const std::string where =
          "contents[" + std::to_string(c) + "].parts[" + std::to_string(p) + "]";
      for (auto it = part.begin(); it != part.end(); ++it)
        if (!known(it.key(), {"text", "inlineData", "inline_data", "fileData", "file_data",
                              "thought", "thoughtSignature", "thought_signature", "mediaResolution",
                              "media_resolution"}))
          return unknown(r, it.key(), where), false;
      if (part.contains("text")) {
        if (!part["text"].is_string())
          return invalid(r, "Invalid value at '" + where + ".text' (TYPE_STRING)"), false;
        texts.push_back(part["text"].get<std::string>());
        continue;
      }
      const auto* inl = part.contains("inlineData")    ? &part["inlineData"]
                        : part.contains("inline_data") ? &part["inline_data"]
                                                       : nullptr;
      if (!inl)
        return invalid(r,
                       "* GenerateContentRequest." + where +
                           ".data: required oneof field 'data' must have one initialized field\n"),
               false;
      for (auto it = inl->begin(); it != inl->end(); ++it)
        if (!known(it.key(), {"mimeType", "mime_type", "data"}))
          return unknown(r, it.key(), where + ".inline_data"), false;
      const std::string mime = inl->contains("mimeType")    ? (*inl)["mimeType"].get<std::string>()
                               : inl->contains("mime_type") ? (*inl)["mime_type"].get<std::string>()
                                                            : std::string();
      static const std::set<std::string> ok_mime{"image/png", "image/jpeg", "image/webp",
                                                 "image/heic", "image/heif"};
      if (!ok_mime.count(mime)) return invalid(r, "Unsupported MIME type: " + mime), false;
      const std::string data = inl->contains("data") && (*inl)["data"].is_string()
                                   ? (*inl)["data"].get<std::string>()
                                   : std::string();
      const auto bytes = plare::http::base64_decode(data);
      if (!bytes || bytes->empty())
        return invalid(r, "Invalid value at '" + where +
                              ".inline_data.data' (TYPE_BYTES), Base64 decoding failed for \"" +
                              data.substr(0, 24) + "\""),
               false;
      try {
        images.push_back(plare::image::decode_png(*bytes));
      } catch (const std::exception&) {
        return invalid(r, "Provided image is not valid"), false;
      }
    }
  }
  for (const char* sys : {"systemInstruction", "system_instruction"})
    if (j.contains(sys)) {
      const auto& s = j[sys];
      if (!s.contains("parts") || !s["parts"].is_array() || s["parts"].empty())
        return invalid(r,
                       "* GenerateContentRequest.system_instruction.parts: contents.parts must "
                       "not be empty.\n"),
               false;
      for (const auto& p : s["parts"])
        if (!p.contains("text")) return invalid(r, "system_instruction parts must be text"), false;
    }
  for (const char* gc : {"generationConfig", "generation_config"})
    if (j.contains(gc)) {
      const auto& g = j[gc];
      for (auto it = g.begin(); it != g.end(); ++it)
        if (!known(it.key(), {"temperature",
                              "topP",
                              "top_p",
                              "topK",
                              "top_k",
                              "candidateCount",
                              "candidate_count",
                              "maxOutputTokens",
                              "max_output_tokens",
                              "stopSequences",
                              "stop_sequences",
                              "presencePenalty",
                              "frequencyPenalty",
                              "seed",
                              "responseLogprobs",
                              "logprobs",
                              "responseMimeType",
                              "response_mime_type",
                              "responseSchema",
                              "response_schema",
                              "responseJsonSchema",
                              "responseModalities",
                              "mediaResolution",
                              "thinkingConfig",
                              "thinking_config"}))
          return unknown(r, it.key(), "generation_config"), false;
      for (const char* tc : {"thinkingConfig", "thinking_config"})
        if (g.contains(tc)) {
          for (auto it = g[tc].begin(); it != g[tc].end(); ++it)
            if (!known(it.key(), {"thinkingBudget", "thinking_budget", "thinkingLevel",
                                  "thinking_level", "includeThoughts", "include_thoughts"}))
              return unknown(r, it.key(), "generation_config.thinking_config"), false;
          if (g[tc].contains("thinkingBudget") && g[tc].contains("thinkingLevel"))
            return invalid(r, "thinking_budget and thinking_level cannot both be set."), false;
        }
      const std::string mime =
          g.value("responseMimeType", g.value("response_mime_type", std::string()));
      if (mime == "text/x.enum") {
        const auto* sc = g.contains("responseSchema")    ? &g["responseSchema"]
                         : g.contains("response_schema") ? &g["response_schema"]
                                                         : nullptr;
        if (!sc || !sc->contains("enum") || !(*sc)["enum"].is_array() || (*sc)["enum"].empty())
          return invalid(r,
                         "For response_mime_type text/x.enum, response_schema must be an enum of "
                         "strings."),
                 false;
        enum_output = true;
        for (const auto& v : (*sc)["enum"]) enum_values.push_back(v.get<std::string>());
      }
    }
  for (const char* ss : {"safetySettings", "safety_settings"})
    if (j.contains(ss)) {
      static const std::set<std::string> cats{
          "HARM_CATEGORY_HARASSMENT", "HARM_CATEGORY_HATE_SPEECH",
          "HARM_CATEGORY_SEXUALLY_EXPLICIT", "HARM_CATEGORY_DANGEROUS_CONTENT",
          "HARM_CATEGORY_CIVIC_INTEGRITY"};
      static const std::set<std::string> th{"BLOCK_LOW_AND_ABOVE",
                                            "BLOCK_MEDIUM_AND_ABOVE",
                                            "BLOCK_ONLY_HIGH",
                                            "BLOCK_NONE",
                                            "OFF",
                                            "HARM_BLOCK_THRESHOLD_UNSPECIFIED"};
      std::set<std::string> seen;
      for (const auto& s : j[ss]) {
        const std::string c = s.value("category", std::string());
        if (!cats.count(c))
          return invalid(r,
                         "Invalid value at 'safety_settings' "
                         "(type.googleapis.com/"
                         "google.ai.generativelanguage.v1beta.HarmCategory), \"" +
                             c + "\""),
                 false;
        if (!th.count(s.value("threshold", std::string())))
          return invalid(r, "Invalid threshold in safety_settings"), false;
        if (!seen.insert(c).second)
          return invalid(r, "Duplicate category in safety_settings: " + c), false;
      }
    }
  return true;
}

int fake_gemini::count_arrival(std::size_t body_hash) {
  std::lock_guard lk(m_);
  return ++arrivals_[body_hash];
}

void fake_gemini::generate(const httplib::Request& q, httplib::Response& r) {
  const auto arrived = std::chrono::steady_clock::now();
  in_flight_guard guard(in_flight_, max_in_flight_);
  const auto h = std::hash<std::string>{}(q.body);
  const int arrival = count_arrival(h);
  if (!auth(q, r)) return record(q, false, fault::none);
  if (!model_known(q.matches[1], r, "generateContent")) return record(q, false, fault::none);
  if (q.body.size() > payload_limit) {
    record(q, false, fault::none);
    return invalid(
        r, "Request payload size exceeds the limit: " + std::to_string(payload_limit) + " bytes.");
  }
  const auto j = nlohmann::json::parse(q.body, nullptr, false);
  if (j.is_discarded()) {
    record(q, false, fault::none);
    return invalid(r, "Invalid JSON payload received. Unexpected token.");
  }
  std::vector<plare::rgb_image> images;
  std::vector<std::string> texts;
  std::vector<std::string> enum_values;
  bool enum_output = false;
  if (!validate(j, r, images, texts, enum_output, enum_values)) {
    problem("rejected request: " + r.body.substr(0, 300));
    return record(q, !images.empty(), fault::none);
  }
  const fault f = faults ? faults(q.body, arrival) : fault::none;
  record(q, !images.empty(), f);
  if (f != fault::none && inject(f, r)) return;
  nlohmann::json res;
  if (!model_answer(j, images, texts, enum_output, enum_values, q.matches[1], h, q.body.size(), r,
                    res))
    return;
  if (f == fault::slow) std::this_thread::sleep_for(std::chrono::duration<double>(slow_seconds));
  if (latency_seconds > 0)
    std::this_thread::sleep_until(arrived +
                                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(latency_seconds)));
  r.status = 200;
  r.set_content(res.dump(2), "application/json; charset=UTF-8");
  if (f != fault::slow) {  // a slow answer arrives after the client gave up: not delivered
    std::lock_guard lk(m_);
    ++delivered_[h];
  }
}

/// The "model": the generateContent response for a validated request (its images, texts and
/// output constraint); false (with the error in `r`) for images it cannot split.
bool fake_gemini::model_answer(const nlohmann::json& j, const std::vector<plare::rgb_image>& images,
                               const std::vector<std::string>& texts, bool enum_output,
                               const std::vector<std::string>& enum_values,
                               const std::string& model, std::size_t h, std::size_t body_size,
                               httplib::Response& r, nlohmann::json& res) {
  // a conversation's model turn (the stage-1 analysis, replayed as received)
  std::string model_turn;
  bool has_model_turn = false;
  for (const auto& c : j["contents"])
    if (c.value("role", std::string()) == "model") {
      has_model_turn = true;
      for (const auto& p : c["parts"])
        if (p.contains("text") && !p.value("thought", false))
          model_turn += p["text"].get<std::string>();
    }

  // the "model"
  std::string text, verdict;
  if (has_model_turn) {
    if (images.empty()) problem("a conversation without the stage-1 images");
    text = verdict_in(model_turn);
    if (!enum_output) problem("a conversation's label request without the enum");
  } else if (!images.empty()) {
    std::vector<plare::rgb_image> a, b;
    if (!split(images, a, b, r)) return false;
    for (const auto* seg : {&a, &b})
      if (check) {
        const std::string p = check(*seg);
        if (!p.empty()) problem(p);
      }
    verdict = rule ? rule(a, b) : "no difference";
    // the digest makes every analysis (and so every stage-2 request) of other images distinct
    std::size_t digest = 0;
    for (const auto& img : images)
      digest = digest * 1000003u ^
               std::hash<std::string_view>{}(std::string_view(
                   reinterpret_cast<const char*>(img.pixels.data()), img.pixels.size()));
    text = enum_output ? verdict
                       : "Clip 1 and clip 2 both show the robot arm near the drawer (images " +
                             std::to_string(digest % 1000000007u) +
                             "). Judging by the frames, VERDICT=" + verdict + ".";
  } else {
    // stage 2: the verdict the stage-1 analysis wrote, as the enum value
    std::string all;
    for (const auto& t : texts) all += t;
    text = verdict_in(all);
  }
  if ((images.empty() || has_model_turn) && enum_output &&
      std::find(enum_values.begin(), enum_values.end(), text) == enum_values.end())
    problem("stage-2 answer '" + text + "' is not one of the enum values");
  const long long prompt_tokens =
      258 * static_cast<long long>(images.size()) + static_cast<long long>(body_size / 4000);
  res = {{"candidates",
          {{{"content", {{"role", "model"}, {"parts", {{{"text", text}}}}}},
            {"finishReason", "STOP"},
            {"index", 0},
            {"safetyRatings",
             {{{"category", "HARM_CATEGORY_HARASSMENT"}, {"probability", "NEGLIGIBLE"}}}}}}},
         {"usageMetadata",
          {{"promptTokenCount", prompt_tokens},
           {"candidatesTokenCount", static_cast<long long>(text.size() / 4 + 1)},
           {"totalTokenCount", prompt_tokens + static_cast<long long>(text.size() / 4 + 1)}}},
         {"modelVersion", model},
         {"responseId", "fake-" + std::to_string(h % 100000)}};
  return true;
}

/// The verdict a stage-1 analysis wrote ("VERDICT=second."), or "no difference" (a problem).
std::string fake_gemini::verdict_in(const std::string& all) {
  const auto p = all.find("VERDICT=");
  if (p == std::string::npos) {
    problem("a label request without the stage-1 analysis");
    return "no difference";
  }
  const auto e = all.find('.', p);
  return all.substr(p + 8, e == std::string::npos ? std::string::npos : e - p - 8);
}

bool fake_gemini::chat_auth(const httplib::Request& q, httplib::Response& r, bool compat) {
  const std::string h = q.get_header_value("Authorization");
  if (h.rfind("Bearer ", 0) != 0) {
    if (compat)
      chat_error(
          r, true, 403,
          "Method doesn't allow unregistered callers (callers without established identity).", "",
          "", "PERMISSION_DENIED");
    else
      chat_error(r, false, 401,
                 "You didn't provide an API key. You need to provide your API key in an "
                 "Authorization header using Bearer auth.",
                 "invalid_request_error", "");
    return false;
  }
  if (h.substr(7) != key) {
    if (compat)
      chat_error(r, true, 400, "API key not valid. Please pass a valid API key.", "", "",
                 "INVALID_ARGUMENT",
                 {{{"@type", "type.googleapis.com/google.rpc.ErrorInfo"},
                   {"reason", "API_KEY_INVALID"},
                   {"domain", "googleapis.com"}}});
    else
      chat_error(r, false, 401, "Incorrect API key provided.", "invalid_request_error",
                 "invalid_api_key");
    return false;
  }
  return true;
}

void fake_gemini::list_models(const httplib::Request& q, httplib::Response& r, bool compat) {
  record(q, false, fault::none);
  if (!chat_auth(q, r, compat)) return;
  nlohmann::json data = nlohmann::json::array();
  for (const auto& m : models)
    data.push_back({{"id", compat ? "models/" + m : m}, {"object", "model"}, {"owned_by", "fake"}});
  r.set_content(nlohmann::json({{"object", "list"}, {"data", data}}).dump(), "application/json");
}

/// Validates a chat request; fills the decoded images, the user texts, the assistant turns'
/// text, and whether the answer must be the label as JSON.
bool fake_gemini::validate_chat(const nlohmann::json& j, httplib::Response& r, bool compat,
                                std::vector<plare::rgb_image>& images, std::string& user_text,
                                std::string& assistant_text, bool& has_assistant,
                                bool& json_label) {
  auto bad = [&](const std::string& m) {
    return chat_error(r, compat, 400, m, "invalid_request_error", ""), false;
  };
  if (!j.is_object()) return bad("We could not parse the JSON body of your request.");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known(it.key(), {"model", "messages", "temperature", "max_tokens", "max_completion_tokens",
                          "response_format", "reasoning_effort", "top_p", "seed", "stop", "n",
                          "stream", "extra_body"}))
      return bad("Unrecognized request argument supplied: " + it.key());
  if (!j.contains("model") || !j["model"].is_string())
    return bad("you must provide a model parameter");
  if (j.value("stream", false)) return bad("fake: streaming is not supported");
  if (j.contains("max_tokens") &&
      (!j["max_tokens"].is_number_integer() || j["max_tokens"].get<long long>() < 1))
    return bad("Invalid 'max_tokens': integer below minimum value.");
  if (!j.contains("messages") || !j["messages"].is_array() || j["messages"].empty())
    return bad("Invalid 'messages': empty array. Expected an array with minimum length 1.");
  for (std::size_t m = 0; m < j["messages"].size(); ++m) {
    const auto& msg = j["messages"][m];
    const std::string where = "messages[" + std::to_string(m) + "]";
    if (!msg.is_object() || !msg.contains("role") || !msg["role"].is_string())
      return bad("Missing required parameter: '" + where + ".role'.");
    const std::string role = msg["role"];
    if (role != "system" && role != "user" && role != "assistant" && role != "developer")
      return bad("Invalid value: '" + role +
                 "'. Supported values are: 'system', 'assistant', 'user', 'developer'.");
    for (auto it = msg.begin(); it != msg.end(); ++it)
      if (!known(it.key(), {"role", "content", "name", "refusal"}))
        return bad("Unrecognized parameter: '" + where + "." + it.key() + "'.");
    if (!msg.contains("content"))
      return bad("Missing required parameter: '" + where + ".content'.");
    const auto& content = msg["content"];
    auto add_text = [&](const std::string& t) {
      (role == "assistant" ? assistant_text : user_text) += t;
    };
    if (role == "assistant") has_assistant = true;
    if (content.is_string()) {
      add_text(content.get<std::string>());
      continue;
    }
    if (!content.is_array() || content.empty())
      return bad("Invalid type for '" + where + ".content'.");
    for (std::size_t p = 0; p < content.size(); ++p) {
      const auto& part = content[p];
      const std::string pw = where + ".content[" + std::to_string(p) + "]";
      const std::string type = part.is_object() ? part.value("type", std::string()) : std::string();
      if (type == "text") {
        if (!part.contains("text") || !part["text"].is_string())
          return bad("Missing required parameter: '" + pw + ".text'.");
        add_text(part["text"].get<std::string>());
        continue;
      }
      if (type != "image_url")
        return bad("Invalid value: '" + type + "'. Supported values are: 'text' and 'image_url'.");
      if (role != "user") return bad("Image URLs are only allowed for messages with role 'user'.");
      if (!part.contains("image_url") || !part["image_url"].is_object() ||
          !part["image_url"].contains("url") || !part["image_url"]["url"].is_string())
        return bad("Missing required parameter: '" + pw + ".image_url.url'.");
      for (auto it = part["image_url"].begin(); it != part["image_url"].end(); ++it)
        if (!known(it.key(), {"url", "detail"}))
          return bad("Unrecognized parameter: '" + pw + ".image_url." + it.key() + "'.");
      if (part["image_url"].contains("detail")) {
        const auto d = part["image_url"]["detail"];
        if (d != "auto" && d != "low" && d != "high") return bad("Invalid value for 'detail'.");
      }
      const std::string url = part["image_url"]["url"];
      const std::string prefix = "data:image/png;base64,";
      if (url.rfind(prefix, 0) != 0)
        return bad("Invalid image URL: '" + pw +
                   ".image_url.url'. Expected a base64-encoded data URL with an image MIME type.");
      const auto bytes = plare::http::base64_decode(url.substr(prefix.size()));
      if (!bytes || bytes->empty()) return bad("Invalid base64 image_url in '" + pw + "'.");
      try {
        images.push_back(plare::image::decode_png(*bytes));
      } catch (const std::exception&) {
        return bad("The image data you provided does not represent a valid image.");
      }
    }
  }
  if (j.contains("response_format")) {
    const auto& rf = j["response_format"];
    const std::string type = rf.is_object() ? rf.value("type", std::string()) : std::string();
    if (type == "json_object")
      json_label = true;
    else if (type == "json_schema") {
      if (!rf.contains("json_schema") || !rf["json_schema"].is_object() ||
          !rf["json_schema"].contains("name") || !rf["json_schema"].contains("schema") ||
          !rf["json_schema"]["schema"].is_object())
        return bad("Missing required parameter: 'response_format.json_schema'.");
      const auto& sc = rf["json_schema"]["schema"];
      if (!sc.contains("properties") || !sc["properties"].contains("label") ||
          !sc["properties"]["label"].contains("enum"))
        return bad("fake: the schema has no label enum");
      json_label = true;
    } else if (type != "text") {
      return bad("Invalid value: '" + type +
                 "'. Supported values are: 'json_object', 'json_schema', and 'text'.");
    }
  }
  return true;
}

void fake_gemini::chat(const httplib::Request& q, httplib::Response& r, bool compat) {
  const auto arrived = std::chrono::steady_clock::now();
  in_flight_guard guard(in_flight_, max_in_flight_);
  const auto h = std::hash<std::string>{}(q.body);
  const int arrival = count_arrival(h);
  if (!chat_auth(q, r, compat)) return record(q, false, fault::none);
  if (q.body.size() > payload_limit) {
    record(q, false, fault::none);
    return chat_error(
        r, compat, 400,
        "Request payload size exceeds the limit: " + std::to_string(payload_limit) + " bytes.",
        "invalid_request_error", "");
  }
  const auto j = nlohmann::json::parse(q.body, nullptr, false);
  std::vector<plare::rgb_image> images;
  std::string user_text, assistant_text;
  bool has_assistant = false, json_label = false;
  if (j.is_discarded() ||
      !validate_chat(j, r, compat, images, user_text, assistant_text, has_assistant, json_label)) {
    if (j.is_discarded())
      chat_error(r, compat, 400, "We could not parse the JSON body of your request.",
                 "invalid_request_error", "");
    problem("rejected request: " + r.body.substr(0, 300));
    return record(q, !images.empty(), fault::none);
  }
  std::string model = j["model"];
  if (compat && model.rfind("models/", 0) == 0) model = model.substr(7);
  if (!models.count(model)) {
    record(q, false, fault::none);
    return chat_error(r, compat, 404,
                      "The model `" + model + "` does not exist or you do not have access to it.",
                      "invalid_request_error", "model_not_found", "NOT_FOUND");
  }
  if (!reject_response_format.empty() && j.contains("response_format")) {
    record(q, !images.empty(), fault::none);
    {
      std::lock_guard lk(m_);
      ++format_rejections_;
    }
    const std::string type = j["response_format"].value("type", std::string());
    if (reject_response_format == "vllm") {
      r.status = 400;
      r.set_content(nlohmann::json({{"object", "error"},
                                    {"message", "response_format " + type +
                                                    " is not supported by this server"},
                                    {"type", "BadRequestError"},
                                    {"param", nullptr},
                                    {"code", 400}})
                        .dump(),
                    "application/json");
    } else if (reject_response_format == "llamacpp") {
      r.status = 400;
      r.set_content(
          nlohmann::json({{"error",
                           {{"code", 400},
                            {"message",
                             "\"json_schema\" is not supported: response_format type must be "
                             "one of \"text\" or \"json_object\", but got: " +
                                 type},
                            {"type", "invalid_request_error"}}}})
              .dump(),
          "application/json");
    } else {
      r.status = 400;
      r.set_content(nlohmann::json({{"error",
                                     {{"message", "Invalid parameter: 'response_format' of type '" +
                                                      type + "' is not supported with this model."},
                                      {"type", "invalid_request_error"},
                                      {"param", "response_format"},
                                      {"code", nullptr}}}})
                        .dump(),
                    "application/json");
    }
    return;
  }
  const fault f = faults ? faults(q.body, arrival) : fault::none;
  record(q, !images.empty(), f);
  if (f != fault::none && inject_chat(f, r, compat)) return;

  std::string text;
  auto label_out = [&](const std::string& verdict) {
    return json_label ? nlohmann::json({{"label", verdict}}).dump() : verdict;
  };
  if (has_assistant) {  // a conversation: the label from the assistant's own analysis
    if (images.empty()) problem("a conversation without the stage-1 images");
    if (!json_label && reject_response_format.empty())
      problem("a conversation's label request without response_format");
    text = label_out(verdict_in(assistant_text));
  } else if (!images.empty()) {
    std::vector<plare::rgb_image> a, b;
    if (!split(images, a, b, r)) return;
    for (const auto* seg : {&a, &b})
      if (check) {
        const std::string p = check(*seg);
        if (!p.empty()) problem(p);
      }
    const std::string verdict = rule ? rule(a, b) : "no difference";
    std::size_t digest = 0;
    for (const auto& img : images)
      digest = digest * 1000003u ^
               std::hash<std::string_view>{}(std::string_view(
                   reinterpret_cast<const char*>(img.pixels.data()), img.pixels.size()));
    text = json_label ? label_out(verdict)
                      : "<think>Compare the last frames.</think>Clip 1 and clip 2 both show the "
                        "robot arm (images " +
                            std::to_string(digest % 1000000007u) +
                            "). Judging by the frames, VERDICT=" + verdict + ".";
  } else {
    text = label_out(verdict_in(user_text));
  }
  if (f == fault::slow) std::this_thread::sleep_for(std::chrono::duration<double>(slow_seconds));
  if (latency_seconds > 0)
    std::this_thread::sleep_until(arrived +
                                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(latency_seconds)));
  const long long prompt_tokens =
      258 * static_cast<long long>(images.size()) + static_cast<long long>(q.body.size() / 4000);
  const long long out_tokens = static_cast<long long>(text.size() / 4 + 1);
  nlohmann::json res = {{"id", "chatcmpl-fake-" + std::to_string(h % 100000)},
                        {"object", "chat.completion"},
                        {"created", 1735142223},
                        {"model", model},
                        {"choices",
                         {{{"index", 0},
                           {"message", {{"role", "assistant"}, {"content", text}}},
                           {"finish_reason", "stop"}}}},
                        {"usage",
                         {{"prompt_tokens", prompt_tokens},
                          {"completion_tokens", out_tokens},
                          {"total_tokens", prompt_tokens + out_tokens}}}};
  r.status = 200;
  r.set_content(res.dump(), "application/json");
  if (f != fault::slow) {
    std::lock_guard lk(m_);
    ++delivered_[h];
  }
}

/// A fault in chat/completions' shapes; false for faults that answer normally later (slow).
bool fake_gemini::inject_chat(fault f, httplib::Response& r, bool compat) {
  switch (f) {
    case fault::rate_limit:
      if (compat) {
        chat_error(r, true, 429, "Resource has been exhausted (e.g. check quota).", "", "",
                   "RESOURCE_EXHAUSTED",
                   {{{"@type", "type.googleapis.com/google.rpc.RetryInfo"}, {"retryDelay", "1s"}}});
      } else {
        chat_error(r, false, 429,
                   "Rate limit reached for requests per min. Please try again in 1s.", "requests",
                   "rate_limit_exceeded");
        r.set_header("Retry-After", "1");
      }
      return true;
    case fault::daily_quota:
      if (compat)
        chat_error(r, true, 429, "You exceeded your current quota.", "", "", "RESOURCE_EXHAUSTED",
                   {{{"@type", "type.googleapis.com/google.rpc.QuotaFailure"},
                     {"violations",
                      {{{"quotaId", "GenerateRequestsPerDayPerProjectPerModel-FreeTier"}}}}}});
      else
        chat_error(r, false, 429,
                   "You exceeded your current quota, please check your plan and billing details.",
                   "insufficient_quota", "insufficient_quota");
      return true;
    case fault::internal:
      chat_error(r, compat, 500, "The server had an error while processing your request.",
                 "server_error", "", "INTERNAL");
      return true;
    case fault::overloaded:
    case fault::retry_after_503:
      chat_error(r, compat, 503, "The model is overloaded. Please try again later.", "server_error",
                 "", "UNAVAILABLE");
      if (f == fault::retry_after_503) r.set_header("Retry-After", "2");
      return true;
    case fault::deadline:
      chat_error(r, compat, 504, "Gateway timeout.", "timeout", "", "DEADLINE_EXCEEDED");
      return true;
    case fault::blocked:
      r.status = 200;
      r.set_content(
          R"({"id":"x","object":"chat.completion","choices":[{"index":0,"message":{"role":"assistant","content":null},"finish_reason":"content_filter"}]})",
          "application/json");
      return true;
    case fault::max_tokens:
      r.status = 200;
      r.set_content(
          R"({"id":"x","object":"chat.completion","choices":[{"index":0,"message":{"role":"assistant","content":"","reasoning_content":"Let me think about clip 1"},"finish_reason":"length"}],"usage":{"prompt_tokens":1600,"completion_tokens":256,"total_tokens":1856}})",
          "application/json");
      return true;
    case fault::safety_finish:
      r.status = 200;
      r.set_content(
          R"({"id":"x","object":"chat.completion","choices":[{"index":0,"message":{"role":"assistant","content":null,"refusal":"I cannot help with that."},"finish_reason":"stop"}]})",
          "application/json");
      return true;
    case fault::malformed_200:
      r.status = 200;
      r.set_content(
          R"({"id":"x","object":"chat.completion","choices":[{"index":0,"message":{"role":"assis)",
          "application/json");
      return true;
    default:
      return inject(f, r);  // 502 HTML, cut bodies, slow: the same on any endpoint
  }
}

bool fake_gemini::split(const std::vector<plare::rgb_image>& images,
                        std::vector<plare::rgb_image>& a, std::vector<plare::rgb_image>& b,
                        httplib::Response& r) {
  if (images.size() % 2)
    return invalid(r, "fake: an odd number of images"), problem("odd number of images"), false;
  const std::size_t half = images.size() / 2;
  auto frames_of = [&](const plare::rgb_image& img, std::vector<plare::rgb_image>& out) {
    if (!composite) return out.push_back(img), true;
    // composite: n frames of frame_width, from the width (algorithm.md D.2 layout)
    const int n = (img.width - 30 - 20 + 10) / (frame_width + 10);
    plare::composite_layout L{frame_width, frame_height, n};
    if (n < 1 || L.width() != img.width || L.height() != img.height) {
      problem("composite of " + std::to_string(img.width) + "x" + std::to_string(img.height) +
              " has no layout");
      return false;
    }
    for (int i = 0; i < n; ++i) out.push_back(plare::composite_frame(img, L, i));
    return true;
  };
  for (std::size_t i = 0; i < images.size(); ++i)
    if (!frames_of(images[i], i < half ? a : b))
      return invalid(r, "Provided image is not valid"), false;
  return true;
}

/// Writes the fault into `r`; false for faults that answer normally later (slow).
bool fake_gemini::inject(fault f, httplib::Response& r) {
  switch (f) {
    case fault::rate_limit:
    case fault::daily_quota: {
      const bool day = f == fault::daily_quota;
      error_body(r, 429, "RESOURCE_EXHAUSTED",
                 "You exceeded your current quota, please check your plan and billing details.",
                 {{{"@type", "type.googleapis.com/google.rpc.QuotaFailure"},
                   {"violations",
                    {{{"quotaMetric",
                       "generativelanguage.googleapis.com/generate_content_free_tier_requests"},
                      {"quotaId", day ? "GenerateRequestsPerDayPerProjectPerModel-FreeTier"
                                      : "GenerateRequestsPerMinutePerProjectPerModel-FreeTier"},
                      {"quotaValue", "10"}}}}},
                  {{"@type", "type.googleapis.com/google.rpc.RetryInfo"}, {"retryDelay", "1s"}}});
      return true;
    }
    case fault::internal:
      error_body(r, 500, "INTERNAL",
                 "An internal error has occurred. Please retry or report in "
                 "https://developers.generativeai.google/guide/troubleshooting");
      return true;
    case fault::overloaded:
      error_body(r, 503, "UNAVAILABLE", "The model is overloaded. Please try again later.");
      return true;
    case fault::retry_after_503:
      error_body(r, 503, "UNAVAILABLE", "The model is overloaded. Please try again later.");
      r.set_header("Retry-After", "2");
      return true;
    case fault::deadline:
      error_body(r, 504, "DEADLINE_EXCEEDED", "Deadline expired before operation could complete.");
      return true;
    case fault::html_502:
      r.status = 502;
      r.set_content(
          "<html><head><title>502 Bad Gateway</title></head><body><h1>Bad "
          "Gateway</h1></body></html>",
          "text/html");
      return true;
    case fault::truncated:
    case fault::dropped: {
      const std::string full =
          R"({"candidates":[{"content":{"role":"model","parts":[{"text":"first"}]},"finishReason":"STOP"}]})";
      const std::size_t send = f == fault::truncated ? full.size() / 2 : 0;
      r.status = 200;
      r.set_content_provider(full.size(), "application/json; charset=UTF-8",
                             [full, send](size_t offset, size_t, httplib::DataSink& sink) {
                               if (offset < send) sink.write(full.data() + offset, send - offset);
                               return false;  // abort the connection mid-body
                             });
      return true;
    }
    case fault::malformed_200:
      r.status = 200;
      r.set_content(R"({"candidates":[{"content":{"role":"model","parts":[{"text":"fir)",
                    "application/json; charset=UTF-8");
      return true;
    case fault::blocked:
      r.status = 200;
      r.set_content(
          R"({"promptFeedback":{"blockReason":"SAFETY","safetyRatings":[]},"usageMetadata":{"promptTokenCount":1600,"totalTokenCount":1600}})",
          "application/json; charset=UTF-8");
      return true;
    case fault::max_tokens:
      r.status = 200;
      r.set_content(
          R"({"candidates":[{"content":{"role":"model"},"finishReason":"MAX_TOKENS","index":0}],"usageMetadata":{"promptTokenCount":1600,"candidatesTokenCount":0,"thoughtsTokenCount":1024,"totalTokenCount":2624}})",
          "application/json; charset=UTF-8");
      return true;
    case fault::safety_finish:
      r.status = 200;
      r.set_content(R"({"candidates":[{"finishReason":"SAFETY","index":0}]})",
                    "application/json; charset=UTF-8");
      return true;
    case fault::slow:
    case fault::none:
      return false;
  }
  return false;
}

std::string fake_gemini::state_of(const job& jb) const {
  const double t =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - jb.created).count();
  if (t < batch_pending_seconds) return "BATCH_STATE_PENDING";
  if (t < batch_pending_seconds + batch_running_seconds) return "BATCH_STATE_RUNNING";
  return "BATCH_STATE_" + jb.outcome;
}

/// The job as an Operation (with its responses once it succeeded, when `with_output`).
nlohmann::json fake_gemini::operation(job& jb, bool with_output) {
  const std::string state = state_of(jb);
  const bool done = state != "BATCH_STATE_PENDING" && state != "BATCH_STATE_RUNNING";
  const auto n = static_cast<long long>(jb.items.size());
  nlohmann::json stats = {{"requestCount", std::to_string(n)}};
  if (!done) stats["pendingRequestCount"] = std::to_string(n);
  nlohmann::json md = {
      {"@type", "type.googleapis.com/google.ai.generativelanguage.v1beta.GenerateContentBatch"},
      {"model", "models/" + jb.model},
      {"displayName", jb.display_name},
      {"name", jb.name},
      {"createTime", jb.create_time},
      {"updateTime", jb.create_time},
      {"batchStats", stats},
      {"state", state}};
  nlohmann::json op = {{"name", jb.name}, {"metadata", md}};
  if (done) op["done"] = true;
  if (state == "BATCH_STATE_FAILED")
    op["error"] = {
        {"code", 13},
        {"message", "Batch failed: an internal error occurred while processing the batch."}};
  if (state == "BATCH_STATE_SUCCEEDED" && with_output) {
    if (!jb.answered) answer_job(jb);
    long long failed = 0;
    for (const auto& it : jb.output) failed += it.contains("error") ? 1 : 0;
    op["metadata"]["batchStats"]["successfulRequestCount"] =
        std::to_string(static_cast<long long>(jb.output.size()) - failed);
    op["metadata"]["batchStats"]["failedRequestCount"] = std::to_string(failed);
    op["metadata"]["output"] = {{"inlinedResponses", {{"inlinedResponses", jb.output}}}};
    op["response"] = {
        {"@type",
         "type.googleapis.com/google.ai.generativelanguage.v1beta.GenerateContentBatchOutput"},
        {"inlinedResponses", {{"inlinedResponses", jb.output}}}};
  }
  return op;
}

/// Every request answered as generateContent would answer it, with the per-item faults.
void fake_gemini::answer_job(job& jb) {
  jb.output = nlohmann::json::array();
  for (const auto& it : jb.items) {
    const nlohmann::json md = it.contains("metadata") ? it["metadata"] : nlohmann::json::object();
    const std::string key = md.value("key", std::string());
    const std::string f = batch_item_fault ? batch_item_fault(key, jb.index) : std::string();
    if (f == "missing") continue;
    nlohmann::json item = {{"metadata", md}};
    if (f == "error") {
      item["error"] = {
          {"code", 13}, {"message", "Internal error encountered."}, {"status", "INTERNAL"}};
    } else if (f == "blocked") {
      item["response"] = {{"promptFeedback", {{"blockReason", "SAFETY"}}},
                          {"usageMetadata", {{"promptTokenCount", 1600}}}};
    } else {
      std::vector<plare::rgb_image> images;
      std::vector<std::string> texts, enum_values;
      bool enum_output = false;
      httplib::Response scratch;
      nlohmann::json res;
      const std::string body = it["request"].dump();
      if (!validate(it["request"], scratch, images, texts, enum_output, enum_values) ||
          !model_answer(it["request"], images, texts, enum_output, enum_values, jb.model,
                        std::hash<std::string>{}(body), body.size(), scratch, res)) {
        item["error"] = {{"code", 3}, {"message", scratch.body}, {"status", "INVALID_ARGUMENT"}};
      } else {
        if (f == "garbage")
          res["candidates"][0]["content"]["parts"] = {
              {{"text", "I am not sure which one, maybe both?"}}};
        item["response"] = res;
        std::lock_guard lk(m_);
        ++delivered_[std::hash<std::string>{}(body)];
      }
    }
    jb.output.push_back(std::move(item));
  }
  jb.answered = true;
}

void fake_gemini::batch_create(const httplib::Request& q, httplib::Response& r) {
  record(q, false, fault::none);
  if (!auth(q, r) || !model_known(q.matches[1], r, "batchGenerateContent")) return;
  if (q.body.size() > batch_payload_limit)
    return invalid(r, "Request payload size exceeds the limit: " +
                          std::to_string(batch_payload_limit) + " bytes.");
  const auto j = nlohmann::json::parse(q.body, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return invalid(r, "Invalid JSON payload received. Unexpected token.");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "batch") return unknown(r, it.key(), "");
  if (!j.contains("batch") || !j["batch"].is_object())
    return invalid(r, "* BatchGenerateContentRequest.batch: batch is required\n");
  const auto& b = j["batch"];
  for (auto it = b.begin(); it != b.end(); ++it)
    if (!known(it.key(),
               {"displayName", "display_name", "inputConfig", "input_config", "model", "priority"}))
      return unknown(r, it.key(), "batch");
  const std::string dn = b.value("displayName", b.value("display_name", std::string()));
  if (dn.empty())
    return invalid(r,
                   "* BatchGenerateContentRequest.batch.display_name: display_name is required\n");
  const auto* ic = b.contains("inputConfig")    ? &b["inputConfig"]
                   : b.contains("input_config") ? &b["input_config"]
                                                : nullptr;
  if (!ic || !ic->is_object())
    return invalid(r,
                   "* BatchGenerateContentRequest.batch.input_config: input_config is required\n");
  if (ic->contains("fileName") || ic->contains("file_name"))
    return invalid(r, "fake: file input is not supported");
  if (!ic->contains("requests") || !(*ic)["requests"].is_object() ||
      !(*ic)["requests"].contains("requests") || !(*ic)["requests"]["requests"].is_array() ||
      (*ic)["requests"]["requests"].empty())
    return invalid(r,
                   "* BatchGenerateContentRequest.batch.input_config.requests.requests: requests "
                   "must not be empty\n");
  const auto& reqs = (*ic)["requests"]["requests"];
  for (std::size_t i = 0; i < reqs.size(); ++i) {
    const auto& it = reqs[i];
    const std::string where = "batch.input_config.requests.requests[" + std::to_string(i) + "]";
    if (!it.is_object() || !it.contains("request"))
      return invalid(r, "* " + where + ".request: request is required\n");
    for (auto k = it.begin(); k != it.end(); ++k)
      if (!known(k.key(), {"request", "metadata"})) return unknown(r, k.key(), where);
    std::vector<plare::rgb_image> images;
    std::vector<std::string> texts, enum_values;
    bool enum_output = false;
    httplib::Response scratch;
    if (!validate(it["request"], scratch, images, texts, enum_output, enum_values)) {
      problem("rejected batch request " + std::to_string(i) + ": " + scratch.body.substr(0, 300));
      const auto e = nlohmann::json::parse(scratch.body, nullptr, false);
      return invalid(
          r, where + ".request: " +
                 (e.is_object() ? e["error"].value("message", std::string()) : scratch.body));
    }
  }
  std::lock_guard lk(bm_);
  job jb;
  jb.index = static_cast<int>(jobs_.size());
  jb.name = "batches/fake" + std::to_string(1000 + jb.index) + "x" + std::to_string(port_);
  jb.display_name = dn;
  jb.model = q.matches[1];
  jb.items.assign(reqs.begin(), reqs.end());
  jb.created = std::chrono::steady_clock::now();
  jb.create_time = "2026-12-17T04:00:" + std::to_string(10 + jb.index % 50) + ".000000Z";
  jb.outcome = batch_outcome ? batch_outcome(jb.index) : "SUCCEEDED";
  jobs_.push_back(std::move(jb));
  if (batch_drop_creates > 0) {
    --batch_drop_creates;
    return (void)inject(fault::dropped, r);
  }
  r.status = 200;
  r.set_content(operation(jobs_.back(), false).dump(2), "application/json; charset=UTF-8");
}

void fake_gemini::batch_get(const httplib::Request& q, httplib::Response& r) {
  record(q, false, fault::none);
  if (!auth(q, r)) return;
  const std::string name = "batches/" + std::string(q.matches[1]);
  std::lock_guard lk(bm_);
  ++batch_polls_;
  for (auto& jb : jobs_)
    if (jb.name == name) {
      r.status = 200;
      r.set_content(operation(jb, true).dump(2), "application/json; charset=UTF-8");
      return;
    }
  error_body(r, 404, "NOT_FOUND", "Requested entity was not found.");
}

void fake_gemini::batch_list(const httplib::Request& q, httplib::Response& r) {
  record(q, false, fault::none);
  if (!auth(q, r)) return;
  std::size_t size = static_cast<std::size_t>(batch_page_size);
  if (q.has_param("pageSize"))
    size = std::min<std::size_t>(size, static_cast<std::size_t>(std::max(
                                           1, std::atoi(q.get_param_value("pageSize").c_str()))));
  const std::size_t from =
      q.has_param("pageToken")
          ? static_cast<std::size_t>(std::atoi(q.get_param_value("pageToken").c_str()))
          : 0;
  std::lock_guard lk(bm_);
  nlohmann::json ops = nlohmann::json::array();
  // newest first, as a listing shows them
  for (std::size_t i = from; i < jobs_.size() && i < from + size; ++i)
    ops.push_back(operation(jobs_[jobs_.size() - 1 - i], false));
  nlohmann::json out = {{"operations", ops}};
  if (from + size < jobs_.size()) out["nextPageToken"] = std::to_string(from + size);
  r.status = 200;
  r.set_content(out.dump(2), "application/json; charset=UTF-8");
}

fake_gemini::fault_fn fault_rate(double rate, std::vector<fault> kinds) {
  return [rate, kinds](const std::string& body, int arrival) {
    if (arrival > 2 || kinds.empty()) return fault::none;
    std::uint64_t x = std::hash<std::string>{}(body) ^
                      (0x9E3779B97F4A7C15ull * static_cast<std::uint64_t>(arrival));
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdull;
    x ^= x >> 33;
    if (static_cast<double>(x % 10000) >= rate * 10000) return fault::none;
    return kinds[(x / 10000) % kinds.size()];
  };
}

}  // namespace plare_test

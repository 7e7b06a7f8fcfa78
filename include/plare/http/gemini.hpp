// SPDX-License-Identifier: MIT
/// @file http/gemini.hpp
/// @brief `gemini_teacher`: PLARE's VLM teacher over Gemini's `generateContent` (v1beta REST),
///        an `AsyncTeacher` over `rendered_segment`s.
///
/// Per pair (algorithm.md D.3, vlm-api.md 1.9 option B):
/// 1. stage 1 sends both segments' images (one composite per segment as PLARE does, or the
///    frames as separate images, each after a caption) with the task description, and asks for
///    an analysis (free text);
/// 2. stage 2 sends that analysis as text only and asks for the label with enum-constrained
///    output: "first", "second" or "no difference" (the equal label).
/// `stages = 1` asks for the label directly with the images.
///
/// The API key goes only into the `x-goog-api-key` header: never into a URL, a message, a
/// stored record or a file (every text that leaves this teacher is passed through `redact`).
/// Failures are results, never labels: the HTTP status and the body (key removed) are kept. An
/// invalid key, a missing permission, an unknown model, a daily quota or `max_cost` stop the run
/// (`stop_reason()`), keeping every answer so far.
#pragma once

#if !defined(PLARE_HAS_HTTP)
#error "plare/http/gemini.hpp needs the plare::http CMake target (it defines PLARE_HAS_HTTP)"
#endif
#if !defined(PLARE_HAS_IMAGE)
#error "plare/http/gemini.hpp needs the plare::image CMake target (PNG encoding)"
#endif

#include <nlohmann/json.hpp>

#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "plare/concepts/teacher.hpp"
#include "plare/core/label.hpp"
#include "plare/http/base64.hpp"
#include "plare/http/client.hpp"
#include "plare/image/png.hpp"
#include "plare/label/crc32c.hpp"
#include "plare/label/frames.hpp"
#include "plare/vision/composite.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {

// ------------------------------------------------------------------------------------------
// prompts

/// The prompt texts of one task. A file holds sections headed by a line `[name]`; the text of a
/// section runs to the next header (leading and trailing blank lines dropped). Slots: `{task}`
/// (the task description), `{frames}` (frames per segment), `{analysis}` (stage 1's answer).
/// Sections: `description` (the task description itself), `system`, `stage1.intro` (before
/// the first segment's images), `stage1.second` (before the second's), `stage1.questions`
/// (after them), `stage2`, `single` (the question of `--stages 1`), `caption` (before each
/// separate frame; slots `{segment}`, `{frame}`, `{frames}`, `{step}`).
struct prompt_templates {
  std::map<std::string, std::string> sections;
  std::string source;  ///< the file they came from (for messages)

  const std::string& at(const std::string& name) const {
    auto it = sections.find(name);
    if (it == sections.end())
      throw data_error(source, name, "the prompt file has no [" + name + "] section");
    return it->second;
  }
  bool has(const std::string& name) const { return sections.count(name) != 0; }
  /// A checksum of every section (names and texts), stored with the labels.
  std::string hash() const {
    std::uint32_t c = 0;
    for (const auto& [k, v] : sections) {
      c = plare::detail::crc32c_update(c, k.data(), k.size());
      c = plare::detail::crc32c_update(c, "\0", 1);
      c = plare::detail::crc32c_update(c, v.data(), v.size());
      c = plare::detail::crc32c_update(c, "\0", 1);
    }
    char buf[16];
    std::snprintf(buf, sizeof buf, "%08x", c);
    return buf;
  }
};

inline prompt_templates parse_prompt_templates(const std::string& text, const std::string& source) {
  prompt_templates t;
  t.source = source;
  std::istringstream in(text);
  std::string line, current, body;
  int line_no = 0;
  auto close = [&] {
    if (current.empty()) return;
    const auto b = body.find_first_not_of("\n");
    const auto e = body.find_last_not_of("\n \t");
    t.sections[current] = b == std::string::npos ? std::string() : body.substr(b, e - b + 1);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (line.size() >= 3 && line.front() == '[' && line.back() == ']' && line.find(' ') == std::string::npos) {
      close();
      current = line.substr(1, line.size() - 2);
      body.clear();
      if (t.sections.count(current))
        throw data_error(source, current, "section [" + current + "] appears twice (line " + std::to_string(line_no) + ")");
      continue;
    }
    if (current.empty()) {
      if (line.find_first_not_of(" \t") != std::string::npos && line.rfind("#", 0) != 0)
        throw data_error(source, "", "line " + std::to_string(line_no) + ": text before the first [section]");
      continue;
    }
    body += line + "\n";
  }
  close();
  for (const char* need : {"description", "stage1.intro", "stage1.second", "stage1.questions", "stage2", "single"})
    if (!t.sections.count(need)) throw data_error(source, need, "the prompt file has no [" + std::string(need) + "] section");
  return t;
}

inline prompt_templates load_prompt_templates(const std::filesystem::path& p) {
  std::ifstream f(p);
  if (!f) throw data_error(p.string(), "", "cannot open the prompt file");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_prompt_templates(ss.str(), p.string());
}

/// Replaces every `{name}` slot of `text` by its value.
inline std::string fill(std::string text, const std::map<std::string, std::string>& slots) {
  for (const auto& [k, v] : slots) {
    const std::string key = "{" + k + "}";
    for (std::size_t pos = 0; (pos = text.find(key, pos)) != std::string::npos; pos += v.size()) text.replace(pos, key.size(), v);
  }
  return text;
}

// ------------------------------------------------------------------------------------------
// answers and errors

/// Every occurrence of `secret` in `text` replaced by "[redacted]" (nothing for an empty secret).
inline std::string redact(std::string text, const std::string& secret) {
  if (secret.empty()) return text;
  for (std::size_t pos = 0; (pos = text.find(secret, pos)) != std::string::npos; pos += 10) text.replace(pos, secret.size(), "[redacted]");
  return text;
}

namespace detail {
inline std::string lower_trim(std::string_view s) {
  std::string out;
  for (char c : s) out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto b = out.find_first_not_of(" \t\r\n"), e = out.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? std::string() : out.substr(b, e - b + 1);
}
inline std::string strip_decorations(std::string s) {
  // quotes, backticks, markdown emphasis, a trailing full stop
  std::string out;
  for (char c : s)
    if (c != '"' && c != '\'' && c != '`' && c != '*') out += c;
  while (!out.empty() && (out.back() == '.' || out.back() == ' ' || out.back() == '\n')) out.pop_back();
  while (!out.empty() && (out.front() == ' ' || out.front() == '\n')) out.erase(out.begin());
  return out;
}
inline std::optional<label> label_word(const std::string& w) {
  static const char* first[] = {"first", "1", "segment 1", "clip 1", "the first", "first segment", "first clip",
                                "segment a", "a", "video 1", "image 1"};
  static const char* second[] = {"second", "2", "segment 2", "clip 2", "the second", "second segment", "second clip",
                                 "segment b", "b", "video 2", "image 2"};
  static const char* equal[] = {"no difference", "no_difference", "none", "equal", "same", "tie", "unsure", "neither",
                                "-1", "no preference", "cannot tell"};
  for (auto* x : first)
    if (w == x) return label::first();
  for (auto* x : second)
    if (w == x) return label::second();
  for (auto* x : equal)
    if (w == x) return label::equal();
  return std::nullopt;
}
}  // namespace detail

/// A label from a model's answer text, as real models write it: the bare enum value, with
/// spaces or quotes, JSON (`{"label": "second"}`), "Segment 2" / "second" / "2" (segments are
/// numbered 1 and 2 in our prompts), `<think>` blocks before it; failing that, the last
/// non-empty line. "No difference" is the equal label; anything else is nullopt (unparseable).
inline std::optional<label> parse_label(std::string_view text) {
  std::string t(text);
  for (std::size_t b; (b = t.find("<think>")) != std::string::npos;) {
    const auto e = t.find("</think>", b);
    t.erase(b, e == std::string::npos ? std::string::npos : e + 8 - b);
  }
  auto one = [](const std::string& s) -> std::optional<label> {
    std::string w = detail::lower_trim(s);
    if (w.rfind("```", 0) == 0) {  // a fenced block: its inside
      const auto nl = w.find('\n');
      const auto end = w.rfind("```");
      if (nl != std::string::npos && end > nl) w = detail::lower_trim(w.substr(nl + 1, end - nl - 1));
    }
    if (!w.empty() && (w.front() == '{' || w.front() == '[')) {
      const auto j = nlohmann::json::parse(w, nullptr, false);
      if (!j.is_discarded()) {
        const nlohmann::json* v = nullptr;
        if (j.is_object())
          for (const char* k : {"label", "answer", "preference", "choice"})
            if (j.contains(k)) v = &j[k];
        if (j.is_array() && j.size() == 1) v = &j[0];
        if (v && v->is_string()) return detail::label_word(detail::lower_trim(v->get<std::string>()));
        if (v && v->is_number_integer()) return detail::label_word(std::to_string(v->get<long long>()));
      }
    }
    w = detail::strip_decorations(w);
    for (const char* prefix : {"answer:", "label:", "final answer:", "preference:"})
      if (w.rfind(prefix, 0) == 0) w = detail::strip_decorations(detail::lower_trim(w.substr(std::strlen(prefix))));
    return detail::label_word(w);
  };
  if (auto l = one(t)) return l;
  // the last non-empty line
  std::istringstream in(t);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  if (!last.empty() && last != t) return one(last);
  return std::nullopt;
}

/// What a generateContent response says.
struct generate_answer {
  bool parsed = false;          ///< the body was a JSON object
  std::string text;             ///< the non-thought parts' text, concatenated
  std::string thoughts;         ///< thought summaries (parts with thought: true)
  std::string finish_reason;    ///< of candidates[0]
  std::string block_reason;     ///< promptFeedback.blockReason (no candidates)
  std::string model_version;
  std::int64_t prompt_tokens = -1, output_tokens = -1, thought_tokens = -1;
  bool has_text() const { return !text.empty(); }
};

/// Parses a 2xx generateContent body (vlm-api.md 1.5); never throws.
inline generate_answer parse_generate_response(const std::string& body) {
  generate_answer a;
  const auto j = nlohmann::json::parse(body, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return a;
  a.parsed = true;
  auto str = [](const nlohmann::json& o, const char* k) {
    return o.is_object() && o.contains(k) && o[k].is_string() ? o[k].get<std::string>() : std::string();
  };
  auto num = [](const nlohmann::json& o, const char* k) -> std::int64_t {
    return o.is_object() && o.contains(k) && o[k].is_number_integer() ? o[k].get<std::int64_t>() : -1;
  };
  a.model_version = str(j, "modelVersion");
  if (j.contains("promptFeedback")) a.block_reason = str(j["promptFeedback"], "blockReason");
  if (j.contains("usageMetadata")) {
    const auto& u = j["usageMetadata"];
    a.prompt_tokens = num(u, "promptTokenCount");
    const auto cand = num(u, "candidatesTokenCount");
    a.thought_tokens = num(u, "thoughtsTokenCount");
    if (cand >= 0 || a.thought_tokens >= 0) a.output_tokens = std::max<std::int64_t>(cand, 0) + std::max<std::int64_t>(a.thought_tokens, 0);
  }
  if (j.contains("candidates") && j["candidates"].is_array() && !j["candidates"].empty()) {
    const auto& c = j["candidates"][0];
    a.finish_reason = str(c, "finishReason");
    if (c.is_object() && c.contains("content") && c["content"].is_object() && c["content"].contains("parts") &&
        c["content"]["parts"].is_array())
      for (const auto& p : c["content"]["parts"]) {
        const std::string t = str(p, "text");
        const bool thought = p.is_object() && p.contains("thought") && p["thought"].is_boolean() && p["thought"].get<bool>();
        (thought ? a.thoughts : a.text) += t;
      }
  }
  return a;
}

/// What a Google error body says (object, array-wrapped object, or not JSON at all).
struct api_error {
  long code = 0;
  std::string status, message;
  std::vector<std::string> reasons;    ///< ErrorInfo reasons (API_KEY_INVALID, SERVICE_DISABLED, ...)
  std::vector<std::string> quota_ids;  ///< QuotaFailure violations
  double retry_delay = -1;             ///< RetryInfo.retryDelay in seconds
  bool json = false;
};

inline double parse_duration_seconds(const std::string& d) {
  if (d.empty() || d.back() != 's') return -1;
  char* end = nullptr;
  const double v = std::strtod(d.c_str(), &end);
  return end == d.c_str() + d.size() - 1 && v >= 0 ? v : -1;
}

inline api_error parse_api_error(const std::string& body) {
  api_error e;
  auto j = nlohmann::json::parse(body, nullptr, false);
  if (j.is_array() && j.size() == 1) j = j[0];
  if (j.is_discarded() || !j.is_object() || !j.contains("error") || !j["error"].is_object()) return e;
  const auto& err = j["error"];
  e.json = true;
  if (err.contains("code") && err["code"].is_number_integer()) e.code = err["code"].get<long>();
  if (err.contains("status") && err["status"].is_string()) e.status = err["status"].get<std::string>();
  if (err.contains("message") && err["message"].is_string()) e.message = err["message"].get<std::string>();
  if (err.contains("details") && err["details"].is_array())
    for (const auto& d : err["details"]) {
      if (!d.is_object()) continue;
      if (d.contains("reason") && d["reason"].is_string()) e.reasons.push_back(d["reason"].get<std::string>());
      if (d.contains("violations") && d["violations"].is_array())
        for (const auto& v : d["violations"])
          if (v.is_object() && v.contains("quotaId") && v["quotaId"].is_string()) e.quota_ids.push_back(v["quotaId"].get<std::string>());
      if (d.contains("retryDelay") && d["retryDelay"].is_string())
        e.retry_delay = parse_duration_seconds(d["retryDelay"].get<std::string>());
    }
  return e;
}

/// A daily quota (quotaId with "PerDay"): retrying before the reset cannot help.
inline bool is_daily_quota(const api_error& e) {
  for (const auto& q : e.quota_ids)
    if (q.find("PerDay") != std::string::npos) return true;
  return false;
}

// ------------------------------------------------------------------------------------------
// the teacher

enum class image_mode { composite, separate };
inline std::string to_string(image_mode m) { return m == image_mode::composite ? "composite" : "separate"; }

struct gemini_options {
  std::string base_url = "https://generativelanguage.googleapis.com";
  std::string model = "gemini-3.5-flash";  ///< a GA flash model (vlm-api.md 1.10); check with ListModels
  std::string api_key;                      ///< sent only as the x-goog-api-key header
  prompt_templates prompts;
  int stages = 2;                           ///< 2: analysis then label; 1: the label directly
  image_mode images = image_mode::composite;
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

/// Running totals (thread-safe snapshot).
struct gemini_usage {
  long long requests = 0, answered_pairs = 0;
  long long prompt_tokens = 0, output_tokens = 0;
  double cost = 0;
  double seconds = 0;  ///< sum of per-pair latencies
};

/// The teacher. Thread-safe `submit` (one I/O thread answers); `prepare` runs on the
/// rendering threads and turns a segment's frames into the PNGs it sends.
class gemini_teacher {
 public:
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = true;

  explicit gemini_teacher(gemini_options o) : opt_(std::move(o)) {
    plare::detail::require(opt_.stages == 1 || opt_.stages == 2, "stages", "must be 1 or 2");
    plare::detail::require(!opt_.model.empty(), "model", "is empty");
    plare::detail::require(!opt_.base_url.empty(), "base-url", "is empty");
    plare::detail::require(opt_.max_cost >= 0 && opt_.price_in >= 0 && opt_.price_out >= 0, "price", "must be >= 0");
    if (opt_.api_key.empty())
      throw usage_error("GEMINI_API_KEY", "is not set: the Gemini teacher needs an API key in the environment");
    if (opt_.prompts.sections.empty()) throw usage_error("prompts", "no prompt templates given");
    if (opt_.api_key.find_first_of("\r\n") != std::string::npos)
      throw usage_error("GEMINI_API_KEY", "contains a line break");
    while (!opt_.base_url.empty() && opt_.base_url.back() == '/') opt_.base_url.pop_back();
    if (opt_.base_url.find('?') != std::string::npos) throw usage_error("base-url", "must not have a query (keys go in a header)");
    task_ = opt_.prompts.at("description");
    auto http_opt = opt_.http;
    http_opt.retry_hint = [](const response& r) { return parse_api_error(r.body).retry_delay; };
    http_opt.permanent = [](const response& r) { return r.status == 429 && is_daily_quota(parse_api_error(r.body)); };
    client_ = std::make_unique<client>(std::move(http_opt));
    if (!opt_.dump_images.empty()) std::filesystem::create_directories(opt_.dump_images);
  }
  gemini_teacher(const gemini_teacher&) = delete;
  gemini_teacher& operator=(const gemini_teacher&) = delete;
  /// Waits for every request: the client, the last member, completes them all (stage-2
  /// requests that stage-1 answers start meanwhile included) before the rest goes.
  ~gemini_teacher() = default;

  /// Model, stages, image mode, prompt hash and generation settings: what defines the answers.
  std::string name() const {
    return "gemini(model=" + opt_.model + ",stages=" + std::to_string(opt_.stages) + ",images=" + to_string(opt_.images) +
           ",prompts=" + opt_.prompts.hash() + ",temperature=" + temperature_text() + ",thinking=" + thinking_text() + ")";
  }
  /// The same as JSON, for the store's settings.
  nlohmann::json settings() const {
    return {{"model", opt_.model},           {"stages", opt_.stages},         {"images", to_string(opt_.images)},
            {"prompts_hash", opt_.prompts.hash()}, {"prompts_file", opt_.prompts.source}, {"temperature", temperature_text()},
            {"thinking", thinking_text()},  {"task", task_}};
  }
  const gemini_options& options() const noexcept { return opt_; }

  /// Why the run must stop (an invalid key, a daily quota, max cost), or empty.
  std::string stop_reason() const {
    std::lock_guard lk(m_);
    return stop_;
  }

  gemini_usage usage() const {
    std::lock_guard lk(m_);
    return usage_;
  }
  /// The cost of `in` input and `out` output tokens at the configured prices.
  double cost_of(std::int64_t in, std::int64_t out) const {
    return (static_cast<double>(std::max<std::int64_t>(in, 0)) * opt_.price_in +
            static_cast<double>(std::max<std::int64_t>(out, 0)) * opt_.price_out) / 1e6;
  }

  /// The model exists and takes generateContent (models.get: one cheap call, no tokens), so a
  /// retired model or a bad key fails before any pair is asked.
  /// @throws usage_error naming --model or GEMINI_API_KEY, plare::error for other failures.
  void check_model() {
    request r;
    r.method = "GET";
    r.url = opt_.base_url + "/v1beta/models/" + opt_.model;
    r.headers = {"x-goog-api-key: " + opt_.api_key};
    const response res = send_and_wait(std::move(r));
    if (res.ok()) {
      const auto j = nlohmann::json::parse(res.body, nullptr, false);
      if (j.is_object() && j.contains("supportedGenerationMethods") && j["supportedGenerationMethods"].is_array()) {
        bool gen = false;
        for (const auto& m : j["supportedGenerationMethods"]) gen |= m.is_string() && m.get<std::string>() == "generateContent";
        if (!gen) throw usage_error("model", opt_.model + " does not support generateContent");
      }
      return;
    }
    const std::string why = fatal_reason(res);
    if (res.status == 404)
      throw usage_error("model", opt_.model + " is not available (HTTP 404): " + redact(parse_api_error(res.body).message, opt_.api_key) +
                                     " Pick a current model (see the README) with --model");
    if (!why.empty()) throw usage_error("GEMINI_API_KEY", why);
    throw error("plare: the Gemini model check failed: " + res.describe() + ": " + excerpt(res.body));
  }

  /// Composes and PNG-encodes what will be sent for `s` (called on a rendering thread).
  template <Real Scalar>
  void prepare(rendered_segment<Scalar>& s) const {
    s.images.clear();
    if (opt_.images == image_mode::composite) {
      s.images.push_back(base64_encode(encode_png(vision::composite(s.frames()))));
    } else {
      for (const auto& f : s.frames()) s.images.push_back(base64_encode(encode_png(f)));
    }
  }

  /// The stage-1 request body (or the single-stage one) for two prepared segments.
  template <FramedSegment S>
  nlohmann::json stage1_body(const S& a, const S& b) const {
    const auto& P = opt_.prompts;
    const std::string frames = std::to_string(a.frames().size());
    nlohmann::json parts = nlohmann::json::array();
    auto text = [&](const std::string& t) { parts.push_back({{"text", t}}); };
    auto images = [&](const S& s, int which) {
      const auto imgs = images_of(s);
      if (opt_.images == image_mode::composite) {
        parts.push_back({{"inlineData", {{"mimeType", "image/png"}, {"data", imgs[0]}}}});
        return;
      }
      for (std::size_t i = 0; i < imgs.size(); ++i) {
        if (P.has("caption"))
          text(fill(P.at("caption"), {{"segment", std::to_string(which)}, {"frame", std::to_string(i + 1)}, {"frames", frames},
                                      {"step", std::to_string(s.frame_steps()[i])}}));
        parts.push_back({{"inlineData", {{"mimeType", "image/png"}, {"data", imgs[i]}}}});
      }
    };
    const std::map<std::string, std::string> slots{{"task", task_}, {"frames", frames}};
    text(fill(P.at("stage1.intro"), slots));
    images(a, 1);
    text(fill(P.at("stage1.second"), slots));
    images(b, 2);
    text(fill(P.at(opt_.stages == 1 ? "single" : "stage1.questions"), slots));
    nlohmann::json body;
    if (P.has("system")) body["systemInstruction"] = {{"parts", {{{"text", fill(P.at("system"), slots)}}}}};
    body["contents"] = {{{"role", "user"}, {"parts", parts}}};
    body["generationConfig"] = generation_config(opt_.stages == 1);
    body["safetySettings"] = safety_settings();
    return body;
  }

  /// The stage-2 (text only, enum-constrained) request body for a stage-1 analysis.
  nlohmann::json stage2_body(const std::string& analysis) const {
    const std::map<std::string, std::string> slots{{"task", task_}, {"analysis", analysis}};
    nlohmann::json body;
    if (opt_.prompts.has("system")) body["systemInstruction"] = {{"parts", {{{"text", fill(opt_.prompts.at("system"), slots)}}}}};
    body["contents"] = {{{"role", "user"}, {"parts", {{{"text", fill(opt_.prompts.at("stage2"), slots)}}}}}};
    body["generationConfig"] = generation_config(true);
    body["safetySettings"] = safety_settings();
    return body;
  }

  template <FramedSegment S>
  teacher_result label(const S& a, const S& b, rng& g) {
    std::promise<teacher_result> p;
    auto f = p.get_future();
    submit(a, b, g, [&p](teacher_result r) { p.set_value(std::move(r)); });
    return f.get();
  }

  template <FramedSegment S>
  void submit(const S& a, const S& b, rng, teacher_completion done) {
    auto st = std::make_shared<pair_state>();
    st->done = std::move(done);
    st->t0 = std::chrono::steady_clock::now();
    {
      std::lock_guard lk(m_);
      if (!stop_.empty()) {
        st->finish(teacher_result::failure("not sent: the run is stopping (" + stop_ + ")"));
        return;
      }
      if (opt_.max_cost > 0) {
        const double per_pair = usage_.answered_pairs > 0 ? usage_.cost / static_cast<double>(usage_.answered_pairs) : prior_pair_cost(a);
        if (usage_.cost + reserved_ + per_pair > opt_.max_cost) {
          stop_ = "the next pair would take the estimated spend past --max-cost " + std::to_string(opt_.max_cost) +
                  " USD (spent " + std::to_string(usage_.cost) + ", " + std::to_string(reserved_) + " in flight)";
          st->finish(teacher_result::failure("not sent: " + stop_));
          return;
        }
        reserved_ += per_pair;
        st->reserved = per_pair;
      }
    }
    std::string body;
    try {
      body = stage1_body(a, b).dump();
      if (!opt_.dump_images.empty()) write_images(a, b);
    } catch (const std::exception& e) {
      finish_pair(st, teacher_result::failure(std::string("could not build the request: ") + e.what()));
      return;
    }
    send_stage(st, std::move(body), 1);
  }

  /// Writes the images of a pair exactly as they are sent (PNG) into `dump_images`, named by
  /// the segments (episode, start, length); each file appears whole (written, then renamed).
  template <FramedSegment S>
  void write_images(const S& a, const S& b) const {
    auto name = [](const S& s) {
      return "ep" + std::to_string(s.episode()) + "_t" + std::to_string(s.start()) + "_l" + std::to_string(s.length());
    };
    int which = 1;
    for (const S* s : {&a, &b}) {
      const auto imgs = images_of(*s);
      for (std::size_t i = 0; i < imgs.size(); ++i) {
        const auto bytes = base64_decode(imgs[i]);
        const auto file = opt_.dump_images / (name(a) + "__" + name(b) + "__seg" + std::to_string(which) +
                                              (imgs.size() > 1 ? "_frame" + std::to_string(i) : std::string()) + ".png");
        const auto tmp = file.string() + ".tmp";
        {
          std::ofstream f(tmp, std::ios::binary);
          f.write(reinterpret_cast<const char*>(bytes->data()), static_cast<std::streamsize>(bytes->size()));
          if (!f) throw data_error(tmp, "", "cannot write a dumped image");
        }
        std::filesystem::rename(tmp, file);
      }
      ++which;
    }
  }

  /// An estimate of one pair's cost before any answer: `images` images of ~258 tokens (an
  /// image up to 768 x 768 is one tile on Gemini 2.x; PLARE's 310 x 670 composite is one), the
  /// prompt texts, and for two stages the analysis read back, with ~600 output tokens of
  /// analysis (thinking off) and a one-word label.
  double estimated_pair_cost(std::int64_t images) const {
    const std::int64_t in = images * 258 + 700 + (opt_.stages == 2 ? 1200 : 0);
    return cost_of(in, opt_.stages == 2 ? 600 : 20);
  }

 private:
  struct pair_state {
    teacher_completion done;
    std::chrono::steady_clock::time_point t0;
    std::string analysis, answer, thoughts, model_version;
    std::int64_t in = 0, out = 0;
    bool tokens_known = false;
    double reserved = 0;
    int http_attempts = 0;
    void finish(teacher_result r) { done(std::move(r)); }
  };

  static std::string excerpt(const std::string& s, std::size_t n = 2000) {
    return s.size() <= n ? s : s.substr(0, n) + "... (" + std::to_string(s.size()) + " bytes)";
  }

  template <FramedSegment S>
  std::vector<std::string> images_of(const S& s) const {
    if constexpr (requires { s.images; }) {
      if (!s.images.empty()) return s.images;
    }
    std::vector<std::string> out;
    if (opt_.images == image_mode::composite) out.push_back(base64_encode(encode_png(vision::composite(s.frames()))));
    else
      for (const auto& f : s.frames()) out.push_back(base64_encode(encode_png(f)));
    return out;
  }

  bool is_v3() const { return opt_.model.rfind("gemini-3", 0) == 0; }
  std::string temperature_text() const {
    if (opt_.temperature >= 0) return std::to_string(opt_.temperature);
    return is_v3() ? "default" : "0";
  }
  std::string thinking_text() const {
    if (is_v3()) return !opt_.thinking_level.empty() ? opt_.thinking_level : (opt_.thinking_budget >= -1 ? "budget " + std::to_string(opt_.thinking_budget) : "low");
    if (opt_.thinking_budget >= -1) return "budget " + std::to_string(opt_.thinking_budget);
    if (opt_.model.rfind("gemini-2.5-pro", 0) == 0) return "budget 128";
    if (opt_.model.rfind("gemini-2.5", 0) == 0) return "budget 0";
    return "none";
  }
  nlohmann::json generation_config(bool label_stage) const {
    nlohmann::json g;
    if (opt_.temperature >= 0) g["temperature"] = opt_.temperature;
    else if (!is_v3()) g["temperature"] = 0.0;
    g["candidateCount"] = 1;
    int max_out = label_stage ? opt_.max_output_tokens_label : opt_.max_output_tokens_analysis;
    if (max_out <= 0) max_out = label_stage ? (is_v3() ? 1024 : 256) : (is_v3() ? 4096 : 2048);
    g["maxOutputTokens"] = max_out;
    const std::string t = thinking_text();
    if (t.rfind("budget ", 0) == 0) g["thinkingConfig"] = {{"thinkingBudget", std::stoi(t.substr(7))}};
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
    for (const char* c : {"HARM_CATEGORY_HARASSMENT", "HARM_CATEGORY_HATE_SPEECH", "HARM_CATEGORY_SEXUALLY_EXPLICIT",
                          "HARM_CATEGORY_DANGEROUS_CONTENT"})
      s.push_back({{"category", c}, {"threshold", "BLOCK_NONE"}});
    return s;
  }
  template <FramedSegment S>
  double prior_pair_cost(const S& a) const {
    return estimated_pair_cost(opt_.images == image_mode::composite ? 2 : 2 * static_cast<std::int64_t>(a.frames().size()));
  }

  request make_request(std::string body) const {
    request r;
    r.url = opt_.base_url + "/v1beta/models/" + opt_.model + ":generateContent";
    r.headers = {"Content-Type: application/json", "x-goog-api-key: " + opt_.api_key};
    r.body = std::move(body);
    return r;
  }

  response send_and_wait(request r) {
    std::promise<response> p;
    auto f = p.get_future();
    client_->send(std::move(r), [&p](response res) { p.set_value(std::move(res)); });
    return f.get();
  }

  /// Non-empty for an answer that means no later request can succeed either.
  std::string fatal_reason(const response& r) const {
    if (r.curl_code != 0) return {};
    const auto e = parse_api_error(r.body);
    bool bad_key = false;
    for (const auto& x : e.reasons) bad_key |= x == "API_KEY_INVALID";
    bad_key |= e.message.find("API key not valid") != std::string::npos || e.message.find("API Key not found") != std::string::npos;
    if (r.status == 400 && bad_key)
      return "the Gemini API refused the key in GEMINI_API_KEY (HTTP 400 API_KEY_INVALID): set a valid key, then rerun "
             "with --retry-failed";
    if (r.status == 401 || r.status == 403)
      return "the Gemini API denied access (HTTP " + std::to_string(r.status) + " " + e.status + ": " +
             redact(e.message, opt_.api_key) + "): check GEMINI_API_KEY and that the API is enabled, then rerun with --retry-failed";
    if (r.status == 404)
      return "model " + opt_.model + " is not available (HTTP 404): choose another with --model";
    if (r.status == 429 && is_daily_quota(e)) {
      std::string q;
      for (const auto& x : e.quota_ids) q += (q.empty() ? "" : ", ") + x;
      return "the daily quota is used up (" + q + "): rerun the same command after the reset (midnight Pacific), or "
             "use another project's key or model";
    }
    return {};
  }

  void send_stage(const std::shared_ptr<pair_state>& st, std::string body, int stage) {
    client_->send(make_request(std::move(body)), [this, st, stage](response r) { on_response(st, std::move(r), stage); });
  }

  void on_response(const std::shared_ptr<pair_state>& st, response r, int stage) {
    st->http_attempts += r.attempts;
    {
      std::lock_guard lk(m_);
      usage_.requests += r.attempts;
    }
    const std::string where = opt_.stages == 1 ? "label request" : (stage == 1 ? "stage 1 (analysis)" : "stage 2 (label)");
    if (!r.ok()) {
      const std::string fatal = fatal_reason(r);
      if (!fatal.empty()) {
        std::lock_guard lk(m_);
        if (stop_.empty()) stop_ = fatal;
      }
      std::string msg = where + " failed after " + std::to_string(r.attempts) + " attempt(s): " + r.describe();
      const auto e = parse_api_error(r.body);
      if (e.json) msg += " " + e.status + ": " + e.message;
      finish_pair(st, teacher_result::failure(redact(msg, opt_.api_key), redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    const auto a = parse_generate_response(r.body);
    if (a.prompt_tokens >= 0) st->in += a.prompt_tokens, st->tokens_known = true;
    if (a.output_tokens >= 0) st->out += a.output_tokens, st->tokens_known = true;
    if (!a.model_version.empty()) st->model_version = a.model_version;
    if (!a.parsed) {
      finish_pair(st, teacher_result::failure(where + ": the response body is not JSON", redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    if (!a.has_text()) {
      std::string why = !a.block_reason.empty() ? "the prompt was blocked (" + a.block_reason + ")"
                        : a.finish_reason == "MAX_TOKENS" ? "MAX_TOKENS without text (thinking used the output budget)"
                        : !a.finish_reason.empty() ? "no text (finishReason " + a.finish_reason + ")"
                                                   : "no candidates";
      finish_pair(st, teacher_result::failure(where + ": " + why, redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    st->thoughts += a.thoughts;
    if (opt_.stages == 2 && stage == 1) {
      st->analysis = a.text;
      std::string body;
      try {
        body = stage2_body(a.text).dump();
      } catch (const std::exception& e) {  // e.g. invalid UTF-8 in the analysis
        finish_pair(st, teacher_result::failure(std::string("could not build the stage-2 request: ") + e.what(), raw_of(*st)));
        return;
      }
      send_stage(st, std::move(body), 2);
      return;
    }
    st->answer = a.text;
    const auto l = parse_label(a.text);
    if (!l) {
      finish_pair(st, teacher_result::failure(where + ": unparseable answer", raw_of(*st)));
      return;
    }
    finish_pair(st, teacher_result::success(*l, raw_of(*st)), true);
  }

  std::string raw_of(const pair_state& st) const {
    nlohmann::json j;
    if (opt_.stages == 2) j["analysis"] = st.analysis;
    j["answer"] = st.answer;
    if (!st.model_version.empty()) j["model_version"] = st.model_version;
    if (!st.thoughts.empty()) j["thoughts"] = st.thoughts;
    return redact(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), opt_.api_key);
  }

  void finish_pair(const std::shared_ptr<pair_state>& st, teacher_result r, bool answered = false) {
    r.latency_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - st->t0).count();
    if (st->tokens_known) {
      r.input_tokens = st->in;
      r.output_tokens = st->out;
    }
    {
      std::lock_guard lk(m_);
      reserved_ -= st->reserved;
      usage_.prompt_tokens += st->in;
      usage_.output_tokens += st->out;
      usage_.cost += cost_of(st->in, st->out);
      usage_.seconds += r.latency_seconds;
      if (answered) ++usage_.answered_pairs;
    }
    st->finish(std::move(r));
  }

  gemini_options opt_;
  std::string task_;
  mutable std::mutex m_;
  std::string stop_;
  gemini_usage usage_;
  double reserved_ = 0;
  std::unique_ptr<client> client_;  // last: destroyed first, while the state its callbacks use lives
};

}  // namespace http
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file http/vlm_teacher.hpp
/// @brief What every HTTP VLM teacher shares, whatever its wire format: prompt files, answer
///        parsing, the pair flow (stage 1, then stage 2 as text or as a conversation, or one
///        stage), `--both-orders`, cost reservation and `max_cost`, stop reasons, usage, the
///        redaction of the key, and the transport (`http::client`: retries, throttle, rpm).
///
/// `vlm_teacher<Protocol>` is the `AsyncTeacher`; a Protocol shapes requests and reads answers
/// for one API (`gemini_protocol` in gemini.hpp: generateContent; `openai_protocol` in
/// openai.hpp: chat/completions). A Protocol provides
/// - `using options_type` (with the common fields the engine reads: base_url, model, api_key,
///   prompts, stages, images, stage2, both_orders, price_in, price_out, max_cost, dump_images,
///   http) and a constructor from `const options_type&` (it checks its own fields, e.g. the key);
/// - `name()`, `settings()`: what defines its answers;
/// - `make_request(body)`: URL and headers (the key only in a header);
/// - `body(prompt_content, label_stage)`, `conversation_body(first, answer, question)`;
/// - `parse(body) -> vlm_answer`, `error_text(body)`, `fatal_reason(response)`;
/// - static `retry_hint(response)` and `permanent(response)` for the client;
/// - `check_model(send)`: a start-up check that fails early on a bad key or model;
/// - optionally `retry_body(response, body) -> optional<string>` with `format_fallback()`: for
///   a label request the server rejected because of a feature it lacks (OpenAI-compatible
///   `response_format`), the body without it; the request is then sent once more with that
///   body, the protocol leaves the feature out of later requests, and `format_fallback()` says
///   why (for the run's summary).
#pragma once

#if !defined(PLARE_HAS_HTTP)
#error "plare/http/vlm_teacher.hpp needs the plare::http CMake target (it defines PLARE_HAS_HTTP)"
#endif
#if !defined(PLARE_HAS_IMAGE)
#error "plare/http/vlm_teacher.hpp needs the plare::image CMake target (PNG encoding)"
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
#include <functional>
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
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

// ------------------------------------------------------------------------------------------
// prompts

/// The prompt texts of one task. A file holds sections headed by a line `[name]`; the text of a
/// section runs to the next header (leading and trailing blank lines dropped). Slots: `{task}`
/// (the task description), `{frames}` (frames per segment), `{analysis}` (stage 1's answer).
/// Sections: `description` (the task description itself), `system`, `stage1.intro` (before
/// the first segment's images), `stage1.second` (before the second's), `stage1.questions`
/// (after them), `stage2`, `single` (the question of `--stages 1`), `caption` (before each
/// separate frame; slots `{segment}`, `{frame}`, `{frames}`, `{step}`), `stage2.conversation`
/// (the question of `--stage2 conversation`, asked after the model's own analysis turn).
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
  /// A checksum of the sections a run uses (names and texts), stored with the labels. The
  /// `stage2.conversation` section counts only for a run that asks it (`conversation`), so
  /// adding it to a prompt file leaves the stores of text-stage-2 runs resumable.
  std::string hash(bool conversation = false) const {
    std::uint32_t c = 0;
    for (const auto& [k, v] : sections) {
      if (!conversation && k == "stage2.conversation") continue;
      c = detail::crc32c_update(c, k.data(), k.size());
      c = detail::crc32c_update(c, "\0", 1);
      c = detail::crc32c_update(c, v.data(), v.size());
      c = detail::crc32c_update(c, "\0", 1);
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
    if (line.size() >= 3 && line.front() == '[' && line.back() == ']' &&
        line.find(' ') == std::string::npos) {
      close();
      current = line.substr(1, line.size() - 2);
      body.clear();
      if (t.sections.count(current))
        throw data_error(
            source, current,
            "section [" + current + "] appears twice (line " + std::to_string(line_no) + ")");
      continue;
    }
    if (current.empty()) {
      if (line.find_first_not_of(" \t") != std::string::npos && line.rfind("#", 0) != 0)
        throw data_error(source, "",
                         "line " + std::to_string(line_no) + ": text before the first [section]");
      continue;
    }
    body += line + "\n";
  }
  close();
  for (const char* need :
       {"description", "stage1.intro", "stage1.second", "stage1.questions", "stage2", "single"})
    if (!t.sections.count(need))
      throw data_error(source, need, "the prompt file has no [" + std::string(need) + "] section");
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
    for (std::size_t pos = 0; (pos = text.find(key, pos)) != std::string::npos; pos += v.size())
      text.replace(pos, key.size(), v);
  }
  return text;
}

// ------------------------------------------------------------------------------------------
// answers and errors

/// Every occurrence of `secret` in `text` replaced by "[redacted]" (nothing for an empty secret).
inline std::string redact(std::string text, const std::string& secret) {
  if (secret.empty()) return text;
  for (std::size_t pos = 0; (pos = text.find(secret, pos)) != std::string::npos; pos += 10)
    text.replace(pos, secret.size(), "[redacted]");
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
  while (!out.empty() && (out.back() == '.' || out.back() == ' ' || out.back() == '\n'))
    out.pop_back();
  while (!out.empty() && (out.front() == ' ' || out.front() == '\n')) out.erase(out.begin());
  return out;
}
inline std::optional<label> label_word(const std::string& w) {
  static const char* first[] = {"first",         "1",          "segment 1", "clip 1", "the first",
                                "first segment", "first clip", "segment a", "a",      "video 1",
                                "image 1"};
  static const char* second[] = {
      "second",      "2",         "segment 2", "clip 2",  "the second", "second segment",
      "second clip", "segment b", "b",         "video 2", "image 2"};
  static const char* equal[] = {
      "no difference", "no_difference", "none", "equal",         "same",       "tie",
      "unsure",        "neither",       "-1",   "no preference", "cannot tell"};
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
      if (nl != std::string::npos && end > nl)
        w = detail::lower_trim(w.substr(nl + 1, end - nl - 1));
    }
    if (!w.empty() && (w.front() == '{' || w.front() == '[')) {
      const auto j = nlohmann::json::parse(w, nullptr, false);
      if (!j.is_discarded()) {
        const nlohmann::json* v = nullptr;
        if (j.is_object())
          for (const char* k : {"label", "answer", "preference", "choice"})
            if (j.contains(k)) v = &j[k];
        if (j.is_array() && j.size() == 1) v = &j[0];
        if (v && v->is_string())
          return detail::label_word(detail::lower_trim(v->get<std::string>()));
        if (v && v->is_number_integer())
          return detail::label_word(std::to_string(v->get<long long>()));
      }
    }
    w = detail::strip_decorations(w);
    for (const char* prefix : {"answer:", "label:", "final answer:", "preference:"})
      if (w.rfind(prefix, 0) == 0)
        w = detail::strip_decorations(detail::lower_trim(w.substr(std::strlen(prefix))));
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

// ------------------------------------------------------------------------------------------
// Google error envelopes (the native API and its OpenAI-compatible endpoint)

/// What a Google error body says (object, array-wrapped object, or not JSON at all).
struct api_error {
  long code = 0;
  std::string status, message;
  std::vector<std::string> reasons;  ///< ErrorInfo reasons (API_KEY_INVALID, SERVICE_DISABLED, ...)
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
  if (j.is_discarded() || !j.is_object() || !j.contains("error") || !j["error"].is_object())
    return e;
  const auto& err = j["error"];
  e.json = true;
  if (err.contains("code") && err["code"].is_number_integer()) e.code = err["code"].get<long>();
  if (err.contains("status") && err["status"].is_string())
    e.status = err["status"].get<std::string>();
  if (err.contains("message") && err["message"].is_string())
    e.message = err["message"].get<std::string>();
  if (err.contains("details") && err["details"].is_array())
    for (const auto& d : err["details"]) {
      if (!d.is_object()) continue;
      if (d.contains("reason") && d["reason"].is_string())
        e.reasons.push_back(d["reason"].get<std::string>());
      if (d.contains("violations") && d["violations"].is_array())
        for (const auto& v : d["violations"])
          if (v.is_object() && v.contains("quotaId") && v["quotaId"].is_string())
            e.quota_ids.push_back(v["quotaId"].get<std::string>());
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
// the shared teacher

enum class image_mode { composite, separate };
inline std::string to_string(image_mode m) {
  return m == image_mode::composite ? "composite" : "separate";
}

/// Stage 2 of a two-stage query (vlm-api.md 1.9): `text` sends the analysis as text only
/// (option B, PLARE's, cheaper); `conversation` re-sends the stage-1 turn with its images, the
/// model's answer as its own turn, and the question (option A: the images are paid again).
enum class stage2_mode { text, conversation };
inline std::string to_string(stage2_mode m) {
  return m == stage2_mode::text ? "text" : "conversation";
}

/// Running totals (thread-safe snapshot).
struct vlm_usage {
  long long requests = 0,
            answered_pairs = 0;  ///< answered_pairs counts each order of --both-orders
  long long prompt_tokens = 0, output_tokens = 0;
  double cost = 0;
  double seconds = 0;  ///< sum of per-pair latencies
};

/// One item of a user turn: a text, or a PNG image (base64, no data-URL prefix).
struct content_item {
  std::string text;
  std::string png_base64;
  bool is_image() const noexcept { return !png_base64.empty(); }
};
/// A single-turn request's content, before a protocol shapes it.
struct prompt_content {
  std::optional<std::string> system;
  std::vector<content_item> items;
};

/// What an answer body says, in common terms.
struct vlm_answer {
  bool parsed = false;   ///< the body was a JSON object
  std::string text;      ///< the answer's text (thoughts excluded)
  std::string thoughts;  ///< thought summaries / reasoning_content
  std::string no_text;   ///< why there is no text, when `text` is empty
  std::string model_version;
  std::int64_t prompt_tokens = -1, output_tokens = -1;
  nlohmann::json turn;  ///< the model's turn as received (replayed by --stage2 conversation)
  bool has_text() const { return !text.empty(); }
};

/// The position-bias statistics of `--both-orders` runs, from stored raw answers: pairs asked
/// in both orders, how many agreed once un-swapped, and how often the model answered "first"
/// in each order (a judge without position bias answers "first" about equally often in both).
struct both_orders_stats {
  long long pairs = 0, agreed = 0, first_ab = 0, first_ba = 0;
  /// Counts one stored raw answer (anything but a both-orders answer is ignored).
  void add(const std::string& raw) {
    const auto j = nlohmann::json::parse(raw, nullptr, false);
    if (!j.is_object() || j.value("orders", std::string()) != "both" || !j.contains("answer_ab") ||
        !j.contains("answer_ba"))
      return;
    ++pairs;
    agreed += j.value("agree", false) ? 1 : 0;
    first_ab += j["answer_ab"] == "first" ? 1 : 0;
    first_ba += j["answer_ba"] == "first" ? 1 : 0;
  }
  double agreement() const {
    return pairs ? static_cast<double>(agreed) / static_cast<double>(pairs) : 0.0;
  }
  double first_share_ab() const {
    return pairs ? static_cast<double>(first_ab) / static_cast<double>(pairs) : 0.0;
  }
  double first_share_ba() const {
    return pairs ? static_cast<double>(first_ba) / static_cast<double>(pairs) : 0.0;
  }
};

namespace detail {
/// A protocol that can resend a label request without a feature the server rejected (see the
/// file comment) and say why it did.
template <class P>
concept has_format_fallback = requires(const P& p, const response& r, const std::string& b) {
  { p.retry_body(r, b) } -> std::convertible_to<std::optional<std::string>>;
  { p.format_fallback() } -> std::convertible_to<std::string>;
};
inline label swapped(label l) {
  if (l.value == preference::first) return label::second();
  if (l.value == preference::second) return label::first();
  return l;
}
}  // namespace detail

/// The teacher. Thread-safe `submit` (one I/O thread answers); `prepare` runs on the
/// rendering threads and turns a segment's frames into the PNGs it sends.
template <class Protocol>
class vlm_teacher {
 public:
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = true;
  using options_type = typename Protocol::options_type;
  using protocol_type = Protocol;

  explicit vlm_teacher(options_type o) : opt_(checked(std::move(o))), proto_(opt_) {
    if (opt_.prompts.sections.empty()) throw usage_error("prompts", "no prompt templates given");
    if (opt_.stage2 == stage2_mode::conversation) {
      detail::require(opt_.stages == 2, "stage2", "conversation needs two stages");
      if (!opt_.prompts.has("stage2.conversation"))
        throw data_error(
            opt_.prompts.source, "stage2.conversation",
            "--stage2 conversation needs a [stage2.conversation] section in the prompt file");
    }
    task_ = opt_.prompts.at("description");
    auto http_opt = opt_.http;
    http_opt.retry_hint = [](const response& r) { return Protocol::retry_hint(r); };
    http_opt.permanent = [](const response& r) { return Protocol::permanent(r); };
    client_ = std::make_unique<client>(std::move(http_opt));
    if (!opt_.dump_images.empty()) std::filesystem::create_directories(opt_.dump_images);
  }
  vlm_teacher(const vlm_teacher&) = delete;
  vlm_teacher& operator=(const vlm_teacher&) = delete;
  /// Waits for every request: the client, the last member, completes them all (stage-2
  /// requests that stage-1 answers start meanwhile included) before the rest goes.
  ~vlm_teacher() = default;

  /// The protocol's name (model, stages, images, prompt hash, generation settings), with the
  /// stage-2 mode and the order check when they are not the defaults (so stores made before
  /// those options resume unchanged).
  std::string name() const {
    std::string n = proto_.name();
    std::string extra;
    if (opt_.stage2 == stage2_mode::conversation) extra += ",stage2=conversation";
    if (opt_.both_orders) extra += ",orders=both";
    if (!extra.empty() && !n.empty() && n.back() == ')') n.insert(n.size() - 1, extra);
    return n;
  }
  /// The same as JSON, for the store's settings.
  nlohmann::json settings() const {
    auto j = proto_.settings();
    if (opt_.stage2 == stage2_mode::conversation) j["stage2"] = "conversation";
    if (opt_.both_orders) j["both_orders"] = true;
    return j;
  }
  const options_type& options() const noexcept { return opt_; }
  const Protocol& protocol() const noexcept { return proto_; }
  /// Why label requests go without constrained output (the server rejected it), or empty.
  std::string format_fallback() const {
    if constexpr (detail::has_format_fallback<Protocol>)
      return proto_.format_fallback();
    else
      return {};
  }

  /// Why the run must stop (an invalid key, a daily quota, max cost), or empty.
  std::string stop_reason() const {
    std::lock_guard lk(m_);
    return stop_;
  }
  vlm_usage usage() const {
    std::lock_guard lk(m_);
    return usage_;
  }
  /// The cost of `in` input and `out` output tokens at the configured prices.
  double cost_of(std::int64_t in, std::int64_t out) const {
    return (static_cast<double>(std::max<std::int64_t>(in, 0)) * opt_.price_in +
            static_cast<double>(std::max<std::int64_t>(out, 0)) * opt_.price_out) /
           1e6;
  }

  /// One cheap call that fails early on a retired model or a bad key (the protocol's check).
  void check_model() {
    proto_.check_model([this](request r) { return send_and_wait(std::move(r)); });
  }

  /// Composes and PNG-encodes what will be sent for `s` (called on a rendering thread).
  template <Real Scalar>
  void prepare(rendered_segment<Scalar>& s) const {
    s.images.clear();
    if (opt_.images == image_mode::composite) {
      s.images.push_back(base64_encode(image::encode_png(composite(s.frames()))));
    } else {
      for (const auto& f : s.frames()) s.images.push_back(base64_encode(image::encode_png(f)));
    }
  }

  /// The stage-1 content (or the single-stage one) for two prepared segments: PLARE's five items
  /// (text, segment 1, text, segment 2, questions), a caption before each separate frame.
  template <FramedSegment S>
  prompt_content stage1_content(const S& a, const S& b) const {
    const auto& P = opt_.prompts;
    const std::string frames = std::to_string(a.frames().size());
    prompt_content c;
    auto text = [&](const std::string& t) { c.items.push_back({t, {}}); };
    auto images = [&](const S& s, int which) {
      const auto imgs = images_of(s);
      if (opt_.images == image_mode::composite) {
        c.items.push_back({{}, imgs[0]});
        return;
      }
      for (std::size_t i = 0; i < imgs.size(); ++i) {
        if (P.has("caption"))
          text(fill(P.at("caption"), {{"segment", std::to_string(which)},
                                      {"frame", std::to_string(i + 1)},
                                      {"frames", frames},
                                      {"step", std::to_string(s.frame_steps()[i])}}));
        c.items.push_back({{}, imgs[i]});
      }
    };
    const std::map<std::string, std::string> slots{{"task", task_}, {"frames", frames}};
    if (P.has("system")) c.system = fill(P.at("system"), slots);
    text(fill(P.at("stage1.intro"), slots));
    images(a, 1);
    text(fill(P.at("stage1.second"), slots));
    images(b, 2);
    text(fill(P.at(opt_.stages == 1 ? "single" : "stage1.questions"), slots));
    return c;
  }
  template <FramedSegment S>
  nlohmann::json stage1_body(const S& a, const S& b) const {
    return proto_.body(stage1_content(a, b), opt_.stages == 1);
  }

  /// The text-only stage-2 request body for a stage-1 analysis.
  nlohmann::json stage2_body(const std::string& analysis) const {
    const std::map<std::string, std::string> slots{{"task", task_}, {"analysis", analysis}};
    prompt_content c;
    if (opt_.prompts.has("system")) c.system = fill(opt_.prompts.at("system"), slots);
    c.items.push_back({fill(opt_.prompts.at("stage2"), slots), {}});
    return proto_.body(c, true);
  }
  /// The conversation stage-2 body: the stage-1 request, the model's answer as its turn, the
  /// question.
  nlohmann::json conversation_body(const nlohmann::json& first, const vlm_answer& analysis) const {
    return proto_.conversation_body(
        first, analysis, fill(opt_.prompts.at("stage2.conversation"), {{"task", task_}}));
  }

  template <FramedSegment S>
  teacher_result label(const S& a, const S& b, rng& g) {
    std::promise<teacher_result> p;
    auto f = p.get_future();
    submit(a, b, g, [&p](teacher_result r) { p.set_value(std::move(r)); });
    return f.get();
  }

  /// Asks one pair; with `both_orders`, asks (a, b) and (b, a) and keeps the label only where
  /// the un-swapped answers agree (else equal), storing both answers.
  template <FramedSegment S>
  void submit(const S& a, const S& b, rng, teacher_completion done) {
    if (!opt_.both_orders) {
      start_flow(a, b, std::move(done));
      return;
    }
    auto both = std::make_shared<both_state>();
    both->done = std::move(done);
    start_flow(a, b, [this, both](teacher_result r) { order_done(both, 0, std::move(r)); });
    start_flow(b, a, [this, both](teacher_result r) { order_done(both, 1, std::move(r)); });
  }

  /// Writes the images of a pair exactly as they are sent (PNG) into `dump_images`, named by
  /// the segments (episode, start, length); each file appears whole (written, then renamed).
  template <FramedSegment S>
  void write_images(const S& a, const S& b) const {
    auto name = [](const S& s) {
      return "ep" + std::to_string(s.episode()) + "_t" + std::to_string(s.start()) + "_l" +
             std::to_string(s.length());
    };
    int which = 1;
    for (const S* s : {&a, &b}) {
      const auto imgs = images_of(*s);
      for (std::size_t i = 0; i < imgs.size(); ++i) {
        const auto bytes = base64_decode(imgs[i]);
        const auto file =
            opt_.dump_images /
            (name(a) + "__" + name(b) + "__seg" + std::to_string(which) +
             (imgs.size() > 1 ? "_frame" + std::to_string(i) : std::string()) + ".png");
        const auto tmp = file.string() + ".tmp";
        {
          std::ofstream f(tmp, std::ios::binary);
          f.write(reinterpret_cast<const char*>(bytes->data()),
                  static_cast<std::streamsize>(bytes->size()));
          if (!f) throw data_error(tmp, "", "cannot write a dumped image");
        }
        std::filesystem::rename(tmp, file);
      }
      ++which;
    }
  }

  /// An estimate of one pair's cost before any answer: `images` images of ~258 tokens (an
  /// image up to 768 x 768 is one tile on Gemini 2.x; PLARE's 310 x 670 composite is one), the
  /// prompt texts, and for two stages the analysis read back (with the images again for a
  /// conversation), with ~600 output tokens of analysis (thinking off) and a one-word label;
  /// twice that with both orders.
  double estimated_pair_cost(std::int64_t images) const {
    return flow_cost_estimate(images) * (opt_.both_orders ? 2.0 : 1.0);
  }

 private:
  struct pair_state {
    teacher_completion done;
    std::chrono::steady_clock::time_point t0;
    std::string analysis, answer, thoughts, model_version;
    nlohmann::json first;  ///< the stage-1 body, kept for a conversation stage 2
    std::int64_t in = 0, out = 0;
    bool tokens_known = false;
    double reserved = 0;
    int http_attempts = 0;
    std::string resend;   ///< a label request's body, kept for `retry_body`
    bool resent = false;  ///< sent again without a rejected feature
    bool plain = false;   ///< the label request went without response_format
    void finish(teacher_result r) { done(std::move(r)); }
  };
  struct both_state {
    std::mutex m;
    teacher_completion done;
    std::optional<teacher_result> r[2];
  };

  static options_type checked(options_type o) {
    detail::require(o.stages == 1 || o.stages == 2, "stages", "must be 1 or 2");
    detail::require(!o.model.empty(), "model", "is empty");
    detail::require(!o.base_url.empty(), "base-url", "is empty");
    detail::require(o.max_cost >= 0 && o.price_in >= 0 && o.price_out >= 0, "price",
                    "must be >= 0");
    while (!o.base_url.empty() && o.base_url.back() == '/') o.base_url.pop_back();
    if (o.base_url.find('?') != std::string::npos)
      throw usage_error("base-url", "must not have a query (keys go in a header)");
    return o;
  }

  double flow_cost_estimate(std::int64_t images) const {
    const bool conv = opt_.stages == 2 && opt_.stage2 == stage2_mode::conversation;
    const std::int64_t in =
        images * 258 + 700 + (opt_.stages == 2 ? 1200 + (conv ? images * 258 : 0) : 0);
    return cost_of(in, opt_.stages == 2 ? 600 : 20);
  }
  template <FramedSegment S>
  double prior_flow_cost(const S& a) const {
    return flow_cost_estimate(opt_.images == image_mode::composite
                                  ? 2
                                  : 2 * static_cast<std::int64_t>(a.frames().size()));
  }

  static std::string excerpt(const std::string& s, std::size_t n = 2000) {
    return s.size() <= n ? s : s.substr(0, n) + "... (" + std::to_string(s.size()) + " bytes)";
  }

  template <FramedSegment S>
  std::vector<std::string> images_of(const S& s) const {
    if constexpr (requires { s.images; }) {
      if (!s.images.empty()) return s.images;
    }
    std::vector<std::string> out;
    if (opt_.images == image_mode::composite)
      out.push_back(base64_encode(image::encode_png(composite(s.frames()))));
    else
      for (const auto& f : s.frames()) out.push_back(base64_encode(image::encode_png(f)));
    return out;
  }

  response send_and_wait(request r) {
    std::promise<response> p;
    auto f = p.get_future();
    client_->send(std::move(r), [&p](response res) { p.set_value(std::move(res)); });
    return f.get();
  }

  /// One order of one pair: the old `submit` (stop and cost checks, stage 1 sent).
  template <FramedSegment S>
  void start_flow(const S& a, const S& b, teacher_completion done) {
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
        const double per_flow = usage_.answered_pairs > 0
                                    ? usage_.cost / static_cast<double>(usage_.answered_pairs)
                                    : prior_flow_cost(a);
        if (usage_.cost + reserved_ + per_flow > opt_.max_cost) {
          stop_ = "the next pair would take the estimated spend past --max-cost " +
                  std::to_string(opt_.max_cost) + " USD (spent " + std::to_string(usage_.cost) +
                  ", " + std::to_string(reserved_) + " in flight)";
          st->finish(teacher_result::failure("not sent: " + stop_));
          return;
        }
        reserved_ += per_flow;
        st->reserved = per_flow;
      }
    }
    std::string body;
    try {
      auto first = stage1_body(a, b);
      body = first.dump();
      if (opt_.stages == 2 && opt_.stage2 == stage2_mode::conversation)
        st->first = std::move(first);
      if (!opt_.dump_images.empty()) write_images(a, b);
    } catch (const std::exception& e) {
      finish_pair(st,
                  teacher_result::failure(std::string("could not build the request: ") + e.what()));
      return;
    }
    send_stage(st, std::move(body), 1);
  }

  void order_done(const std::shared_ptr<both_state>& both, int which, teacher_result r) {
    {
      std::lock_guard lk(both->m);
      both->r[which] = std::move(r);
      if (!both->r[0] || !both->r[1]) return;
    }
    const teacher_result& ab = *both->r[0];
    const teacher_result& ba = *both->r[1];
    auto as_json = [](const std::string& raw) {
      auto j = nlohmann::json::parse(raw, nullptr, false);
      return j.is_discarded() ? nlohmann::json(raw) : j;
    };
    nlohmann::json raw = {{"orders", "both"}, {"ab", as_json(ab.raw)}, {"ba", as_json(ba.raw)}};
    teacher_result out;
    if (ab.ok() && ba.ok()) {
      const plare::label la = *ab.value, lb = detail::swapped(*ba.value);
      const bool agree = la == lb;
      raw["answer_ab"] = std::string(to_string(la.value));
      raw["answer_ba"] =
          std::string(to_string(ba.value->value));  // as answered, in the swapped order
      raw["agree"] = agree;
      out = teacher_result::success(
          agree ? la : plare::label::equal(),
          redact(raw.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), opt_.api_key));
    } else {
      std::string why;
      if (!ab.ok()) why += "order (a, b): " + ab.error;
      if (!ba.ok()) why += std::string(why.empty() ? "" : "; ") + "order (b, a): " + ba.error;
      if (ab.ok()) raw["answer_ab"] = std::string(to_string(ab.value->value));
      if (ba.ok()) raw["answer_ba"] = std::string(to_string(ba.value->value));
      out = teacher_result::failure(
          why,
          redact(raw.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), opt_.api_key));
    }
    out.latency_seconds = std::max(ab.latency_seconds, ba.latency_seconds);
    if (ab.input_tokens >= 0 || ba.input_tokens >= 0)
      out.input_tokens =
          std::max<std::int64_t>(ab.input_tokens, 0) + std::max<std::int64_t>(ba.input_tokens, 0);
    if (ab.output_tokens >= 0 || ba.output_tokens >= 0)
      out.output_tokens =
          std::max<std::int64_t>(ab.output_tokens, 0) + std::max<std::int64_t>(ba.output_tokens, 0);
    auto done = std::move(both->done);
    done(std::move(out));
  }

  void send_stage(const std::shared_ptr<pair_state>& st, std::string body, int stage) {
    if constexpr (detail::has_format_fallback<Protocol>) {
      if ((stage == 2 || opt_.stages == 1) && !st->resent) {
        st->plain = !proto_.format_fallback().empty() &&
                    body.find("\"response_format\"") == std::string::npos;
        st->resend = body;
      }
    }
    client_->send(proto_.make_request(std::move(body)),
                  [this, st, stage](response r) { on_response(st, std::move(r), stage); });
  }

  void on_response(const std::shared_ptr<pair_state>& st, response r, int stage) {
    st->http_attempts += r.attempts;
    {
      std::lock_guard lk(m_);
      usage_.requests += r.attempts;
    }
    const bool conv = opt_.stage2 == stage2_mode::conversation;
    const std::string where = opt_.stages == 1 ? "label request"
                              : stage == 1     ? "stage 1 (analysis)"
                              : conv           ? "stage 2 (label, conversation)"
                                               : "stage 2 (label)";
    if constexpr (detail::has_format_fallback<Protocol>) {
      if (r.ok()) std::string().swap(st->resend);  // answered: no resend
    }
    if (!r.ok()) {
      if constexpr (detail::has_format_fallback<Protocol>) {
        if (!st->resent && !st->resend.empty()) {
          if (auto body = proto_.retry_body(r, st->resend)) {
            st->resent = st->plain = true;
            st->resend.clear();
            send_stage(st, std::move(*body), stage);
            return;
          }
        }
      }
      const std::string fatal = proto_.fatal_reason(r);
      if (!fatal.empty()) {
        std::lock_guard lk(m_);
        if (stop_.empty()) stop_ = fatal;
      }
      std::string msg =
          where + " failed after " + std::to_string(r.attempts) + " attempt(s): " + r.describe();
      msg += proto_.error_text(r.body);
      finish_pair(st, teacher_result::failure(redact(msg, opt_.api_key),
                                              redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    const vlm_answer a = proto_.parse(r.body);
    if (a.prompt_tokens >= 0) st->in += a.prompt_tokens, st->tokens_known = true;
    if (a.output_tokens >= 0) st->out += a.output_tokens, st->tokens_known = true;
    if (!a.model_version.empty()) st->model_version = a.model_version;
    if (!a.parsed) {
      finish_pair(st, teacher_result::failure(where + ": the response body is not JSON",
                                              redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    if (!a.has_text()) {
      finish_pair(st, teacher_result::failure(where + ": " + a.no_text,
                                              redact(excerpt(r.body), opt_.api_key)));
      return;
    }
    st->thoughts += a.thoughts;
    if (opt_.stages == 2 && stage == 1) {
      st->analysis = a.text;
      std::string body;
      try {
        body = (conv ? conversation_body(st->first, a) : stage2_body(a.text)).dump();
        st->first = nlohmann::json();      // the images are in the body now; free them
      } catch (const std::exception& e) {  // e.g. invalid UTF-8 in the analysis
        finish_pair(
            st, teacher_result::failure(
                    std::string("could not build the stage-2 request: ") + e.what(), raw_of(*st)));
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
    if (st.plain && st.resent)
      j["response_format"] = "none (the server rejected it; the answer was parsed from plain text)";
    else if (st.plain)
      j["response_format"] = "none (left out after the server rejected it)";
    return redact(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), opt_.api_key);
  }

  void finish_pair(const std::shared_ptr<pair_state>& st, teacher_result r, bool answered = false) {
    r.latency_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - st->t0).count();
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

  options_type opt_;
  Protocol proto_;  // reads opt_; declared after it
  std::string task_;
  mutable std::mutex m_;
  std::string stop_;
  vlm_usage usage_;
  double reserved_ = 0;
  std::unique_ptr<client>
      client_;  // last: destroyed first, while the state its callbacks use lives
};

}  // namespace http
PLARE_END_NAMESPACE

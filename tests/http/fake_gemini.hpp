// SPDX-License-Identifier: MIT
// A loopback fake of Gemini's generateContent API (vlm-api.md 6.3) on cpp-httplib: it validates
// requests as the real service does (auth, model, unknown fields, roles, base64, MIME types,
// PNGs, payload size), answers by a rule the test sets on the decoded images, and injects faults
// on demand. Everything it saw is recorded for assertions.
//
// It also speaks the OpenAI-compatible chat/completions API (vlm-api.md 2, 6.3): POST
// /v1/chat/completions with Bearer auth and OpenAI-shaped errors, and POST
// /v1beta/openai/chat/completions (Gemini's endpoint) with Google errors wrapped in an array;
// GET .../models lists the models. A conversation (a model or assistant turn after the images)
// is answered from that turn's analysis.
//
// And the Batch API (vlm-api.md 1.11): POST /v1beta/models/{model}:batchGenerateContent with
// inline requests (each validated as generateContent validates it) creates a job, an Operation
// named batches/...; GET /v1beta/batches/{id} polls it (PENDING, then RUNNING, then its end
// state after configurable times; a succeeded job carries inline responses, answered by the
// same rule, with per-item faults on demand); GET /v1beta/batches lists jobs, paged.
//
// Split in two (issue 23, build cost): this header declares what the tests use; the server, its
// handlers and cpp-httplib live in fake_gemini.cpp, compiled once into the plare_fake_gemini
// library that the fake-server tests link. As a header of in-class functions, each of the five
// test translation units generated them all again: 311 s of CPU for the five at -O3, 210 s
// without, plus 29 s for fake_gemini.cpp once.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json_fwd.hpp>
#include <plare/core/image.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace plare_test {

/// How much slower than a Release build this build runs: PLARE_TEST_TIME_SCALE (1 when unset).
/// The ThreadSanitizer job (.ci/tsan.sh) sets it, so that the client's total timeout and the
/// fake's "slow" answer (which must outlast that timeout) both stretch: under TSan an ordinary
/// answer of the fake took longer than the 1 s timeout, the client retried, and the fake
/// counted the body as answered twice.
inline double time_scale() {
  const char* s = std::getenv("PLARE_TEST_TIME_SCALE");
  const double v = s ? std::atof(s) : 1.0;
  return v >= 1.0 ? v : 1.0;
}

enum class fault {
  none,
  rate_limit,       // 429 RESOURCE_EXHAUSTED with QuotaFailure (per minute) + RetryInfo "1s"
  daily_quota,      // 429 with a PerDay quotaId (not retryable)
  internal,         // 500 INTERNAL
  overloaded,       // 503 UNAVAILABLE "The model is overloaded."
  deadline,         // 504 DEADLINE_EXCEEDED
  html_502,         // 502 with an HTML body from a front-end
  truncated,        // 200, Content-Length of the whole body, half of it sent, connection closed
  dropped,          // headers, then the connection closes with no body
  slow,             // the answer after `slow_seconds` (longer than the client's timeout)
  malformed_200,    // 200 with a body that is not JSON (not retryable: a bad answer)
  blocked,          // 200, no candidates, promptFeedback.blockReason SAFETY
  max_tokens,       // 200, finishReason MAX_TOKENS, no parts
  safety_finish,    // 200, finishReason SAFETY, no parts
  retry_after_503,  // 503 with a Retry-After header
};

const char* fault_name(fault f);

/// The retryable faults (each must end in an answer after retries).
const std::vector<fault>& retryable_faults();

class fake_gemini {
 public:
  struct recorded {
    std::string method, path, api_key_header, query_key, body;
    std::string bearer;  // the Authorization: Bearer token (chat/completions)
    bool has_images = false;
    fault injected = fault::none;
  };
  /// What the "model" decides from the decoded images of the two segments (each a list of
  /// frames): "first", "second" or "no difference".
  using rule_fn = std::function<std::string(const std::vector<plare::rgb_image>&,
                                            const std::vector<plare::rgb_image>&)>;
  /// Checks one segment's decoded frames (e.g. against frames the test rendered): "" if fine.
  using check_fn = std::function<std::string(const std::vector<plare::rgb_image>&)>;
  /// Which fault (if any) to inject for the `arrival`-th (1-based) request with this body.
  using fault_fn = std::function<fault(const std::string& body, int arrival)>;

  std::string key = "fake-key-9f3a1c77e0b24d58";
  std::set<std::string> models{"gemini-test-flash", "gemini-2.5-flash"};
  int frame_width = 200, frame_height = 200;
  bool composite = true;  // images are one composite per segment (else frames)
  std::size_t payload_limit = 20u << 20;
  double slow_seconds = 1.5 * time_scale();
  double latency_seconds =
      0;  // every answer leaves this long after its request arrived (a model's time per call)
  rule_fn rule;
  check_fn check;
  fault_fn faults;
  /// chat/completions without constrained output: a request with `response_format` gets a 400
  /// in one server's shape: "openai" (param response_format), "vllm" (top-level message),
  /// "llamacpp" (its older json_schema refusal); "" accepts it.
  std::string reject_response_format;

  // --- the Batch API
  double batch_pending_seconds = 0.05;          ///< a new job is PENDING this long, then RUNNING
  double batch_running_seconds = 0.2;           ///< ... this long, then in its end state
  std::size_t batch_payload_limit = 20u << 20;  ///< the inline limit
  int batch_page_size = 10;  ///< jobs per page of the list (its default pageSize)
  /// The next this many creates make their job, then drop the connection before the answer (a
  /// create that "failed" although the job exists).
  int batch_drop_creates = 0;
  /// The end state of the `index`-th job created (0-based): "SUCCEEDED" (default), "FAILED",
  /// "EXPIRED" or "CANCELLED".
  std::function<std::string(int index)> batch_outcome;
  /// A per-item fault in a succeeded job, by the request's key: "" (answered), "error" (the
  /// item is an error status), "blocked" (a blocked prompt, no candidates), "garbage" (an answer
  /// no label parses from), "missing" (no output item at all).
  std::function<std::string(const std::string& key, int index)> batch_item_fault;

  explicit fake_gemini(int threads = 48);
  ~fake_gemini();
  fake_gemini(const fake_gemini&) = delete;
  fake_gemini& operator=(const fake_gemini&) = delete;
  /// How long an idle keep-alive connection is kept (before start; default 1 s).
  void keep_alive_seconds(int s);

  void start();
  void stop();
  std::string base_url() const;

  // --- observations (thread-safe copies)
  std::vector<recorded> requests() const;
  std::vector<std::string> problems() const;
  int max_in_flight() const { return max_in_flight_.load(); }
  /// Batch jobs created, and polls (GET of one job) answered.
  int batch_creates() const;
  int batch_polls() const;
  /// The keys of the `index`-th job's requests, in order.
  std::vector<std::string> batch_keys(int index) const;
  /// Requests refused for their response_format (`reject_response_format`).
  int format_rejections() const;
  std::map<fault, int> fault_counts() const;
  /// Request bodies (stage 1 with images, or stage 2) answered successfully more than once.
  int answered_twice() const;
  int delivered(const std::string& body) const;
  std::size_t distinct_delivered() const;
  void reset_counts();

 private:
  struct job;  // a Batch API job (fake_gemini.cpp)

  bool auth(const httplib::Request& q, httplib::Response& r);
  bool model_known(const std::string& m, httplib::Response& r, const char* method);
  void get_model(const httplib::Request& q, httplib::Response& r);
  void record(const httplib::Request& q, bool images, fault f);
  /// How many times a request with this body hash has arrived, this one counted (retries of one
  /// request share a body: the faults keyed on "the n-th arrival" read this).
  int count_arrival(std::size_t body_hash);
  void problem(const std::string& p);
  bool validate(const nlohmann::json& j, httplib::Response& r,
                std::vector<plare::rgb_image>& images, std::vector<std::string>& texts,
                bool& enum_output, std::vector<std::string>& enum_values);
  void generate(const httplib::Request& q, httplib::Response& r);
  bool model_answer(const nlohmann::json& j, const std::vector<plare::rgb_image>& images,
                    const std::vector<std::string>& texts, bool enum_output,
                    const std::vector<std::string>& enum_values, const std::string& model,
                    std::size_t h, std::size_t body_size, httplib::Response& r,
                    nlohmann::json& res);
  std::string verdict_in(const std::string& all);
  bool chat_auth(const httplib::Request& q, httplib::Response& r, bool compat);
  void list_models(const httplib::Request& q, httplib::Response& r, bool compat);
  bool validate_chat(const nlohmann::json& j, httplib::Response& r, bool compat,
                     std::vector<plare::rgb_image>& images, std::string& user_text,
                     std::string& assistant_text, bool& has_assistant, bool& json_label);
  void chat(const httplib::Request& q, httplib::Response& r, bool compat);
  bool inject_chat(fault f, httplib::Response& r, bool compat);
  bool split(const std::vector<plare::rgb_image>& images, std::vector<plare::rgb_image>& a,
             std::vector<plare::rgb_image>& b, httplib::Response& r);
  bool inject(fault f, httplib::Response& r);
  std::string state_of(const job& jb) const;
  nlohmann::json operation(job& jb, bool with_output);
  void answer_job(job& jb);
  void batch_create(const httplib::Request& q, httplib::Response& r);
  void batch_get(const httplib::Request& q, httplib::Response& r);
  void batch_list(const httplib::Request& q, httplib::Response& r);

  std::unique_ptr<httplib::Server> svr_;
  std::thread thread_;
  int port_ = 0;
  mutable std::mutex m_;
  std::vector<recorded> log_;
  std::vector<std::string> problems_;
  std::map<std::size_t, int> arrivals_, delivered_;
  std::map<fault, int> fault_counts_;
  int format_rejections_ = 0;
  mutable std::mutex bm_;  // the batch jobs (answering one takes m_ inside)
  std::vector<job> jobs_;
  int batch_polls_ = 0;
  std::atomic<int> in_flight_{0}, max_in_flight_{0};
};

/// 20% of first and second arrivals of a body get one of `kinds` (by a hash of body and
/// arrival, so reruns see the same faults); later arrivals none, so every request ends answered
/// within three attempts.
fake_gemini::fault_fn fault_rate(double rate, std::vector<fault> kinds);

}  // namespace plare_test

// SPDX-License-Identifier: MIT
/// @file http/client.hpp
/// @brief An asynchronous HTTP client for VLM APIs: one I/O thread drives a libcurl multi handle
///        (keep-alive connection reuse, a cap on connections per host, a ramp-up of concurrent
///        transfers), with retries on 408/429/500/502/503/504 and transport errors (exponential
///        backoff with full jitter, honouring `Retry-After` and an API-given hint such as
///        Gemini's `RetryInfo.retryDelay`), one throttle shared by every request after a 429, and
///        an optional requests-per-minute cap. Waits are measured on an injectable `clock`, so
///        tests shorten them without changing the logic (vlm-api.md 1.8, 5).
///
/// Secrets: headers are never logged (no CURLOPT_VERBOSE) and never copied into a `response`;
/// error texts name the URL, which must not carry a key (send keys in headers).
#pragma once

#include "plare/http/curl_global.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <queue>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "plare/core/rng.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The time backoff, throttles and rate caps are measured in. The default is real time; a test
/// clock runs faster, so a 60 s backoff takes 60 s of clock time but little real time.
class clock {
 public:
  using time_point = std::chrono::steady_clock::time_point;
  using duration = std::chrono::steady_clock::duration;
  virtual ~clock() = default;
  virtual time_point now() const { return std::chrono::steady_clock::now(); }
  /// The real time that `d` of this clock takes.
  virtual duration real(duration d) const { return d; }
};

/// A clock running `factor` times faster than real time (factor > 0).
class fast_clock final : public clock {
 public:
  explicit fast_clock(double factor) : factor_(factor), start_(std::chrono::steady_clock::now()) {
    detail::require(factor > 0, "clock factor", "must be positive");
  }
  time_point now() const override {
    const auto real_elapsed = std::chrono::steady_clock::now() - start_;
    return start_ + std::chrono::duration_cast<duration>(real_elapsed * factor_);
  }
  duration real(duration d) const override {
    return std::chrono::duration_cast<duration>(d / factor_);
  }

 private:
  double factor_;
  time_point start_;
};

struct request {
  std::string method = "POST";  ///< POST or GET
  std::string url;
  std::vector<std::string> headers;  ///< "Name: value" (secrets allowed: they are never echoed)
  std::string body;
};

struct response {
  long status = 0;  ///< HTTP status; 0 when no response arrived (see curl_code)
  std::string body;
  std::string content_type;
  std::string retry_after;    ///< the Retry-After header, if any
  int curl_code = 0;          ///< CURLcode of the last attempt (0: a response arrived)
  std::string curl_error;     ///< libcurl's message for it
  double seconds = 0;         ///< wall time of the last attempt
  int attempts = 0;           ///< attempts made
  double waited_seconds = 0;  ///< clock time spent waiting between attempts
  bool ok() const noexcept { return curl_code == 0 && status >= 200 && status < 300; }
  /// One line for messages: "HTTP 503" or "network error (28: Timeout was reached)".
  std::string describe() const {
    if (curl_code != 0)
      return "network error (" + std::to_string(curl_code) + ": " + curl_error + ")";
    return "HTTP " + std::to_string(status);
  }
};

struct retry_policy {
  int max_attempts = 5;       ///< including the first (the Gemini SDK's default)
  double base_seconds = 1.0;  ///< backoff before attempt k+1: U(0, min(cap, base 2^k))
  double cap_seconds = 60.0;
  double overloaded_base_seconds = 5.0;  ///< the base after a 503 (overload lasts)
};

struct client_options {
  long connect_timeout_ms = 10000;  ///< not below a few seconds (SYN retries, vlm-api.md 6.4)
  long total_timeout_ms = 180000;   ///< thinking models answer late; nothing streams before
  long max_host_connections = 8;    ///< connections to one host (reused with keep-alive)
  /// Ramp-up: at most `ramp_start` transfers at first, one more every `ramp_step_ms` of real
  /// time, so a burst does not open every connection at once (a small listen backlog drops SYNs).
  long ramp_start = 4;
  long ramp_step_ms = 50;
  double rpm = 0;  ///< requests (attempts) started per minute of clock time; 0: no cap
  retry_policy retry;
  std::size_t max_response_bytes = std::size_t{32} << 20;
  std::shared_ptr<const clock> time = std::make_shared<clock>();
  std::uint64_t jitter_seed = 0x6a177e4ull;
  /// A server's own wait hint in seconds for a failed response (e.g. RetryInfo); < 0: none.
  std::function<double(const response&)> retry_hint;
  /// True for a response that must not be retried although its status is retryable (a daily
  /// quota: retrying cannot help before the reset).
  std::function<bool(const response&)> permanent;
};

namespace detail {
inline bool retryable_status(long s) noexcept {
  return s == 408 || s == 429 || s == 500 || s == 502 || s == 503 || s == 504;
}
/// Transport errors worth another attempt (vlm-api.md 5.6).
inline bool retryable_curl(int c) noexcept {
  switch (c) {
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_COULDNT_CONNECT:
    case CURLE_OPERATION_TIMEDOUT:
    case CURLE_SSL_CONNECT_ERROR:
    case CURLE_GOT_NOTHING:
    case CURLE_SEND_ERROR:
    case CURLE_RECV_ERROR:
    case CURLE_PARTIAL_FILE:
    case CURLE_HTTP2:
    case CURLE_HTTP2_STREAM:
      return true;
    default:
      return false;
  }
}
/// Retry-After as seconds (delta-seconds form; an HTTP date is ignored), or -1.
inline double parse_retry_after(const std::string& v) {
  if (v.empty()) return -1;
  char* end = nullptr;
  const double s = std::strtod(v.c_str(), &end);
  return end != v.c_str() && s >= 0 ? s : -1;
}
}  // namespace detail

/// The client. `send` may be called from any thread; `done` runs on the I/O thread, exactly
/// once per `send`. The destructor completes every request first (waiting retries are made at
/// once, without their wait).
class client {
 public:
  explicit client(client_options o) : opt_(std::move(o)), jitter_(opt_.jitter_seed) {
    ensure_curl_initialised();
    if (!opt_.time) opt_.time = std::make_shared<clock>();
    detail::require(opt_.retry.max_attempts >= 1, "retries", "max_attempts must be >= 1");
    multi_ = curl_multi_init();
    if (!multi_) throw error("plare: curl_multi_init failed");
    curl_multi_setopt(multi_, CURLMOPT_MAX_HOST_CONNECTIONS, opt_.max_host_connections);
    curl_multi_setopt(multi_, CURLMOPT_MAX_TOTAL_CONNECTIONS, opt_.max_host_connections);
    started_ = std::chrono::steady_clock::now();
    io_ = std::thread([this] { loop(); });
  }
  client(const client&) = delete;
  client& operator=(const client&) = delete;
  ~client() {
    {
      std::lock_guard lk(m_);
      closing_ = true;
    }
    curl_multi_wakeup(multi_);
    io_.join();
    curl_multi_cleanup(multi_);
  }

  void send(request r, std::function<void(response)> done) {
    auto j = std::make_unique<job>();
    j->req = std::move(r);
    j->done = std::move(done);
    j->max_bytes = opt_.max_response_bytes;
    for (const auto& h : j->req.headers) j->headers = curl_slist_append(j->headers, h.c_str());
    j->headers = curl_slist_append(j->headers, "Expect:");  // no 100-continue wait on big bodies
    {
      std::lock_guard lk(m_);
      ++outstanding_;
      incoming_.push_back(std::move(j));
    }
    curl_multi_wakeup(multi_);
  }

  /// Requests sent and not yet completed.
  std::size_t outstanding() const {
    std::lock_guard lk(m_);
    return outstanding_;
  }
  /// Attempts started so far (first tries and retries).
  long long attempts() const noexcept { return attempts_.load(); }
  /// Largest number of transfers that were active at once.
  long long max_active() const noexcept { return max_active_.load(); }

 private:
  struct job {
    request req;
    std::function<void(response)> done;
    curl_slist* headers = nullptr;
    CURL* easy = nullptr;
    response res;
    std::string body, retry_after, content_type;
    char errbuf[CURL_ERROR_SIZE] = {0};
    int attempt = 0;
    double backoff_base = 0;
    clock::time_point due{};
    std::chrono::steady_clock::time_point started{};
    bool too_big = false;
    std::size_t max_bytes = 0;
    ~job() {
      if (easy) curl_easy_cleanup(easy);
      curl_slist_free_all(headers);
    }
  };
  struct due_later {
    bool operator()(const job* a, const job* b) const { return a->due > b->due; }
  };

  static std::size_t on_body(char* p, std::size_t size, std::size_t n, void* ud) {
    auto* j = static_cast<job*>(ud);
    const std::size_t len = size * n;
    if (j->body.size() + len > j->max_bytes) {
      j->too_big = true;
      return 0;
    }
    j->body.append(p, len);
    return len;
  }
  static std::size_t on_header(char* p, std::size_t size, std::size_t n, void* ud) {
    auto* j = static_cast<job*>(ud);
    const std::size_t len = size * n;
    std::string line(p, len);
    const auto colon = line.find(':');
    if (colon != std::string::npos) {
      std::string name = line.substr(0, colon);
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::string value = line.substr(colon + 1);
      const auto b = value.find_first_not_of(" \t"), e = value.find_last_not_of(" \t\r\n");
      value = b == std::string::npos ? std::string() : value.substr(b, e - b + 1);
      if (name == "retry-after") j->retry_after = value;
      if (name == "content-type") j->content_type = value;
    } else if (line.rfind("HTTP/", 0) == 0) {  // a new response (after a redirect or 100): reset
      j->retry_after.clear();
      j->content_type.clear();
    }
    return len;
  }

  void start(job* j) {
    j->body.clear();
    j->retry_after.clear();
    j->content_type.clear();
    j->too_big = false;
    j->errbuf[0] = 0;
    if (!j->easy)
      j->easy = curl_easy_init();
    else
      curl_easy_reset(j->easy);
    CURL* e = j->easy;
    curl_easy_setopt(e, CURLOPT_URL, j->req.url.c_str());
    curl_easy_setopt(e, CURLOPT_HTTPHEADER, j->headers);
    if (j->req.method == "POST") {
      curl_easy_setopt(e, CURLOPT_POST, 1L);
      curl_easy_setopt(e, CURLOPT_POSTFIELDS, j->req.body.data());
      curl_easy_setopt(e, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(j->req.body.size()));
    } else {
      curl_easy_setopt(e, CURLOPT_HTTPGET, 1L);
    }
    curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, &client::on_body);
    curl_easy_setopt(e, CURLOPT_WRITEDATA, j);
    curl_easy_setopt(e, CURLOPT_HEADERFUNCTION, &client::on_header);
    curl_easy_setopt(e, CURLOPT_HEADERDATA, j);
    curl_easy_setopt(e, CURLOPT_CONNECTTIMEOUT_MS, opt_.connect_timeout_ms);
    curl_easy_setopt(e, CURLOPT_TIMEOUT_MS, opt_.total_timeout_ms);
    curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(e, CURLOPT_TCP_KEEPALIVE, 1L);
    curl_easy_setopt(e, CURLOPT_TCP_KEEPIDLE, 60L);
    curl_easy_setopt(e, CURLOPT_TCP_KEEPINTVL, 30L);
    curl_easy_setopt(e, CURLOPT_ACCEPT_ENCODING, "");
    curl_easy_setopt(e, CURLOPT_FAILONERROR, 0L);
    curl_easy_setopt(e, CURLOPT_FOLLOWLOCATION, 0L);
    curl_easy_setopt(e, CURLOPT_ERRORBUFFER, j->errbuf);
    curl_easy_setopt(e, CURLOPT_PROTOCOLS_STR, "https,http");
    curl_easy_setopt(e, CURLOPT_PRIVATE, j);
    if (is_loopback(j->req.url))
      curl_easy_setopt(e, CURLOPT_PROXY, "");  // a CI proxy variable cannot break tests
    j->started = std::chrono::steady_clock::now();
    ++j->attempt;
    attempts_.fetch_add(1);
    curl_multi_add_handle(multi_, e);
    ++active_;
    max_active_.store(std::max<long long>(max_active_.load(), active_));
  }

  static bool is_loopback(const std::string& url) {
    const auto p = url.find("://");
    const std::string host = p == std::string::npos ? url : url.substr(p + 3);
    return host.rfind("127.", 0) == 0 || host.rfind("localhost", 0) == 0 ||
           host.rfind("[::1]", 0) == 0;
  }

  double backoff(job* j, const response& r) {
    double base = opt_.retry.base_seconds;
    if (r.status == 503) base = std::max(base, opt_.retry.overloaded_base_seconds);
    const double top = std::min(opt_.retry.cap_seconds, base * std::pow(2.0, j->attempt - 1));
    double wait = uniform01(jitter_) * top;  // full jitter
    const double ra = detail::parse_retry_after(r.retry_after);
    if (ra >= 0) wait = std::max(wait, ra);
    if (opt_.retry_hint) wait = std::max(wait, opt_.retry_hint(r));
    return wait;
  }

  /// Whether a new attempt may start now; else when (clock time) it may.
  bool may_start(clock::time_point now, clock::time_point& when) {
    when = now;
    if (now < pause_until_) when = pause_until_;
    if (opt_.rpm > 0) {
      const auto spacing = std::chrono::duration_cast<clock::duration>(
          std::chrono::duration<double>(60.0 / opt_.rpm));
      if (have_last_start_ && now < last_start_ + spacing)
        when = std::max(when, last_start_ + spacing);
    }
    if (when > now) return false;
    const auto ramp_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::steady_clock::now() - started_)
                             .count();
    const long limit = opt_.ramp_step_ms > 0
                           ? opt_.ramp_start + static_cast<long>(ramp_ms / opt_.ramp_step_ms)
                           : 1L << 30;
    return active_ < limit;
  }

  void finish(job* j) {
    response r;
    r.curl_code = j->res.curl_code;
    r.curl_error = j->res.curl_error;
    r.status = j->res.status;
    r.body = std::move(j->body);
    r.retry_after = j->retry_after;
    r.content_type = j->content_type;
    r.seconds = j->res.seconds;
    r.attempts = j->attempt;
    r.waited_seconds = j->res.waited_seconds;
    auto done = std::move(j->done);
    {
      std::lock_guard lk(m_);
      --outstanding_;
    }
    delete j;
    try {
      done(std::move(r));
    } catch (...) {  // a completion must not throw into the I/O loop; nothing to report it to
    }
  }

  void on_done(CURLMsg* msg) {
    job* j = nullptr;
    curl_easy_getinfo(msg->easy_handle, CURLINFO_PRIVATE, reinterpret_cast<char**>(&j));
    curl_multi_remove_handle(multi_, msg->easy_handle);
    --active_;
    const CURLcode code = msg->data.result;
    long status = 0;
    curl_easy_getinfo(j->easy, CURLINFO_RESPONSE_CODE, &status);
    j->res.curl_code = static_cast<int>(code);
    j->res.curl_error = code == CURLE_OK
                            ? std::string()
                            : (j->errbuf[0] ? std::string(j->errbuf) : curl_easy_strerror(code));
    if (j->too_big)
      j->res.curl_error =
          "response larger than " + std::to_string(opt_.max_response_bytes) + " bytes";
    j->res.status = code == CURLE_OK ? status : 0;
    j->res.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - j->started).count();
    response view;
    view.status = j->res.status;
    view.curl_code = j->res.curl_code;
    view.body = j->body;
    view.retry_after = j->retry_after;
    const bool retry_kind =
        code == CURLE_OK ? detail::retryable_status(status) : detail::retryable_curl(code);
    const bool permanent = code == CURLE_OK && opt_.permanent && opt_.permanent(view);
    if (retry_kind && !permanent && j->attempt < opt_.retry.max_attempts && !closing_now()) {
      const double wait = backoff(j, view);
      const auto now = opt_.time->now();
      j->due =
          now + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(wait));
      j->res.waited_seconds += wait;
      if (status == 429 && code == CURLE_OK)
        pause_until_ = std::max(pause_until_, j->due);  // shared throttle
      waiting_.push(j);
      return;
    }
    finish(j);
  }

  bool closing_now() {
    std::lock_guard lk(m_);
    return closing_;
  }

  void loop() {
    std::deque<job*> ready;  // first attempts, in order of arrival
    for (;;) {
      bool closing;
      {
        std::lock_guard lk(m_);
        for (auto& j : incoming_) ready.push_back(j.release());
        incoming_.clear();
        closing = closing_;
      }
      const auto now = opt_.time->now();
      // due retries go first, then new requests, as far as throttle, rate cap and ramp allow
      clock::time_point next_wake = now + std::chrono::hours(1);
      for (;;) {
        job* j = nullptr;
        bool from_waiting = false;
        if (!waiting_.empty() && (closing || waiting_.top()->due <= now)) {
          j = waiting_.top();
          from_waiting = true;
        } else if (!ready.empty()) {
          j = ready.front();
        }
        if (!j) break;
        clock::time_point when;
        if (!closing && !may_start(now, when)) {
          next_wake = std::min(next_wake, when > now ? when : now + std::chrono::milliseconds(5));
          break;
        }
        if (from_waiting)
          waiting_.pop();
        else
          ready.pop_front();
        last_start_ = now;
        have_last_start_ = true;
        start(j);
      }
      int running = 0;
      curl_multi_perform(multi_, &running);
      int left = 0;
      while (CURLMsg* msg = curl_multi_info_read(multi_, &left))
        if (msg->msg == CURLMSG_DONE) on_done(msg);
      // after the completions: a retry one of them just scheduled is the next due (taken before
      // them, its wait was the idle poll's, up to 1 s, instead of its backoff)
      if (!waiting_.empty()) next_wake = std::min(next_wake, waiting_.top()->due);
      if (closing && ready.empty() && waiting_.empty() && active_ == 0) {
        std::lock_guard lk(m_);
        if (incoming_.empty()) return;
        continue;
      }
      const auto wait_real = opt_.time->real(next_wake - opt_.time->now());
      long ms = static_cast<long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(wait_real).count());
      // every wake-up that matters is covered: socket activity and libcurl's own timers end the
      // poll, `send` and the destructor call curl_multi_wakeup, and `next_wake` is the next due
      // retry, throttle end, rate slot or ramp step; the cap only bounds an idle loop's sleep
      // (an idle wake-up 5 times a second cost about 0.4 ms of CPU a second, issue 18)
      ms = std::clamp(ms, 0L, 1000L);
      if (!waiting_.empty() || !ready.empty() || active_ > 0 || ms > 0)
        curl_multi_poll(multi_, nullptr, 0, static_cast<int>(std::max(ms, 1L)), nullptr);
    }
  }

  client_options opt_;
  CURLM* multi_ = nullptr;
  mutable std::mutex m_;
  std::vector<std::unique_ptr<job>> incoming_;
  std::size_t outstanding_ = 0;
  bool closing_ = false;
  // I/O thread only
  std::priority_queue<job*, std::vector<job*>, due_later> waiting_;
  long active_ = 0;
  clock::time_point pause_until_{};
  clock::time_point last_start_{};
  bool have_last_start_ = false;
  std::chrono::steady_clock::time_point started_;
  rng jitter_;
  std::atomic<long long> attempts_{0}, max_active_{0};
  std::thread io_;
};

}  // namespace http
PLARE_END_NAMESPACE

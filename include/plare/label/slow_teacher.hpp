// SPDX-License-Identifier: MIT
/// @file label/slow_teacher.hpp
/// @brief `slow_teacher`: a stand-in for a remote VLM (a delay per answer, seeded failures,
///        synthetic token counts), both thread-safe and asynchronous, for tests and benchmarks of
///        labelling runs.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <queue>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "plare/concepts/teacher.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/segment.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
/// Prefers the segment with the higher sum of rewards (equal within 1e-9): the default answer of
/// a slow teacher, so tests can check labels without the teacher/ component.
struct return_order_teacher {
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = true;
  std::string name() const { return "return-order"; }
  template <Segment S>
  teacher_result label(const S& a, const S& b, rng&) const {
    const double ra = a.rewards().sum(), rb = b.rewards().sum();
    const plare::label l = rb > ra + 1e-9   ? plare::label::second()
                           : ra > rb + 1e-9 ? plare::label::first()
                                            : plare::label::equal();
    return teacher_result::success(l);
  }
};
}  // namespace detail

struct slow_teacher_options {
  double delay_seconds = 0.05;  ///< mean time per answer
  double jitter = 0.5;          ///< delay is uniform in delay * [1 - jitter, 1 + jitter]
  double failure_rate = 0.0;    ///< probability that a request fails (drawn from the pair's rng)
  /// Called at every request with the two segments (e.g. to count calls in a side file). Must be
  /// thread-safe; not part of the name.
  std::function<void(const segment_ref&, const segment_ref&)> on_call;
};

/// Answers like `Inner` after a delay, or fails with a 503-like error with probability
/// `failure_rate`. Which requests fail depends only on the rng passed in (the run derives it per
/// pair and attempt), so failures are reproducible and a retry draws afresh.
///
/// Synchronous (`label` sleeps, thread-safe when `Inner` is) and asynchronous (`submit` returns
/// at once; one timer thread delivers answers at their due time, like one HTTP I/O thread).
template <class Inner = detail::return_order_teacher>
class slow_teacher {
 public:
  using teacher_concept = teacher_tag;
  static constexpr bool thread_safe = is_thread_safe_teacher<Inner>;

  explicit slow_teacher(slow_teacher_options o = {}, Inner inner = {})
      : opt_(std::move(o)), inner_(std::move(inner)) {
    detail::require(opt_.delay_seconds >= 0, "delay_seconds", "must be >= 0");
    detail::require(opt_.jitter >= 0 && opt_.jitter <= 1, "jitter", "must be in [0, 1]");
    detail::require(opt_.failure_rate >= 0 && opt_.failure_rate <= 1, "failure_rate",
                    "must be in [0, 1]");
  }
  slow_teacher(const slow_teacher&) = delete;
  slow_teacher& operator=(const slow_teacher&) = delete;
  /// Delivers every outstanding answer (at its due time) before returning.
  ~slow_teacher() {
    {
      std::lock_guard lk(m_);
      stop_ = true;
      cv_.notify_all();
    }
    if (timer_.joinable()) timer_.join();
  }

  /// The delay is left out: it changes when answers come, not what they are.
  std::string name() const {
    return "slow(fail=" + std::to_string(opt_.failure_rate) + "," + std::string(inner_.name()) +
           ")";
  }

  template <Segment S>
  teacher_result label(const S& a, const S& b, rng& g) {
    double delay = 0;
    auto r = answer(a, b, g, delay);
    std::this_thread::sleep_for(std::chrono::duration<double>(delay));
    return r;
  }

  template <Segment S>
  void submit(const S& a, const S& b, rng g, teacher_completion done) {
    double delay = 0;
    auto r = answer(a, b, g, delay);
    const auto due = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(delay));
    std::lock_guard lk(m_);
    if (!timer_.joinable()) timer_ = std::thread([this] { timer_loop(); });
    due_.push({due, seq_++, std::move(r), std::move(done)});
    cv_.notify_all();
  }

  /// Requests made so far (both forms).
  long long calls() const noexcept { return calls_.load(); }

 private:
  struct job {
    std::chrono::steady_clock::time_point due;
    std::uint64_t seq;
    teacher_result result;
    teacher_completion done;
    bool operator>(const job& o) const { return due != o.due ? due > o.due : seq > o.seq; }
  };

  template <Segment S>
  teacher_result answer(const S& a, const S& b, rng& g, double& delay) {
    calls_.fetch_add(1);
    if (opt_.on_call) {
      if constexpr (requires { a.ref(); }) opt_.on_call(a.ref(), b.ref());
    }
    // fixed draw order: fail?, delay, then the inner teacher's own draws
    const bool fail = bernoulli(g, opt_.failure_rate);
    delay = opt_.delay_seconds * (1.0 + opt_.jitter * (2.0 * uniform01(g) - 1.0));
    teacher_result r =
        fail ? teacher_result::failure("simulated HTTP 503 UNAVAILABLE: The model is overloaded.",
                                       "{\"error\":{\"code\":503,\"status\":\"UNAVAILABLE\"}}")
             : inner_.label(a, b, g);
    if (r.ok() && r.raw.empty()) r.raw = std::string("answer: ") + std::to_string(r.value->code());
    r.latency_seconds = delay;
    r.input_tokens = 2 * 3 * 258 + 120;  // two segments of three 258-token images plus a prompt
    r.output_tokens = fail ? 0 : static_cast<std::int64_t>(r.raw.size() / 4 + 1);
    return r;
  }

  void timer_loop() {
    std::unique_lock lk(m_);
    for (;;) {
      if (due_.empty()) {
        if (stop_) return;
        cv_.wait(lk);
        continue;
      }
      const auto next = due_.top().due;
      if (std::chrono::steady_clock::now() < next) {
        cv_.wait_until(lk, next);
        continue;
      }
      job j = std::move(const_cast<job&>(due_.top()));
      due_.pop();
      lk.unlock();
      j.done(std::move(j.result));
      lk.lock();
    }
  }

  slow_teacher_options opt_;
  Inner inner_;
  std::atomic<long long> calls_{0};
  std::mutex m_;
  std::condition_variable cv_;
  std::priority_queue<job, std::vector<job>, std::greater<>> due_;
  std::uint64_t seq_ = 0;
  bool stop_ = false;
  std::thread timer_;
};

PLARE_END_NAMESPACE

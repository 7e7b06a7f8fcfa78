// SPDX-License-Identifier: MIT
/// @file io/label_run.hpp
/// @brief The labelling run: N pairs from a dataset asked of a teacher, every
/// answer written to
///        a label store as it arrives, resumable after any crash, with many
///        requests in flight.
///
/// What PLARE's loop lacked (algorithm.md D.3): it kept answers in memory until
/// the end, died on the third failure of any call and always restarted from
/// pair 0. Here
/// - every finished request (label or failure) is a durable store record before
/// it counts;
/// - a rerun with the same settings asks only the pairs that have no record
/// (and, with
///   `retry_failed`, the pairs whose latest record is a failure); different
///   settings are refused (N is not a setting: a larger N labels more pairs, a
///   smaller one returns the first N);
/// - a failure is a record, never a label, and never stops the run;
/// - pair k's segments and the teacher's randomness come from streams of the
/// seed indexed by k
///   (and the attempt), so neither order, concurrency nor restarts change any
///   answer.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/label_run.hpp needs the plare::io CMake target (nlohmann-json)"
#endif

#include <algorithm>
#include <atomic>
#include <chrono>
#include <concepts>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "plare/concepts/frame_selector.hpp"
#include "plare/concepts/pair_sampler.hpp"
#include "plare/concepts/teacher.hpp"
#include "plare/core/preference.hpp"
#include "plare/core/sampling.hpp"
#include "plare/io/label_store.hpp"
#include "plare/label/frames.hpp"
#include "plare/label/samplers.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and
/// plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

// ------------------------------------------------------------------------------------------
// options, progress, results

struct label_run_options {
  std::filesystem::path store;  ///< the label store (created if missing, resumed if present)
  index pairs = 0;              ///< N
  std::uint64_t seed = 0;       ///< the teacher's randomness: stream k of this seed for pair k
  index max_in_flight = 1;      ///< requests outstanding at once (1 for a teacher that is neither
                                ///< thread-safe nor asynchronous, whatever is asked)
  bool retry_failed = false;    ///< ask again, once, every pair whose latest record is a failure
  /// Stop (with an error naming the last failure) once this many requests in a
  /// row have failed: a teacher that fails everything (a bad API key, a daily
  /// quota) should not be asked N times. 0: never stop.
  index max_failures_in_a_row = 0;
  durability store_durability = durability::sync;
  std::string dataset_path;  ///< recorded in the settings (not compared: the
                             ///< data are fingerprinted)
  /// Further settings that must match on resume (e.g. the CLI's teacher
  /// options).
  nlohmann::json extra_settings = nlohmann::json::object();
};

/// Counts at a moment of the run; `labelled` and `failed` are over all N pairs.
struct label_run_progress {
  index total = 0;     ///< N
  index labelled = 0;  ///< pairs with a label
  index failed = 0;    ///< pairs whose latest record is a failure
  index asked = 0;     ///< requests finished in this run
  index retried = 0;   ///< of those, retries of failed pairs
  index to_ask = 0;    ///< requests this run set out to make
  index in_flight = 0;
  double elapsed_seconds = 0;
};

struct label_run_callbacks {
  /// After each record is durable, on the thread that called `run_labelling`,
  /// in the order the store acknowledged them.
  std::function<void(const store_record&)> on_record;
  std::function<void(const label_run_progress&)> on_progress;
};

struct label_run_summary {
  index pairs = 0;
  index labelled = 0;          ///< pairs with a label at the end (resumed + new)
  index failed = 0;            ///< pairs whose latest record is a failure at the end
  index unasked = 0;           ///< pairs with no record (0 unless the run was stopped)
  index resumed_labels = 0;    ///< labels found in the store at start
  index resumed_failures = 0;  ///< failures found at start
  index asked = 0;             ///< requests made by this run
  index new_labels = 0, new_failures = 0;
  index retried = 0, retried_ok = 0;
  index beyond = 0;                   ///< records for pairs >= N (from a run with a larger N)
  std::uint64_t truncated_bytes = 0;  ///< torn tail removed at open
  std::string mode;                   ///< "serial", "threads(K)" or "async(K)"
  /// The store predates the states fingerprint (its header's dataset entry has
  /// no "states_crc32c"): it was resumed on the rest of the dataset's
  /// fingerprint, and whether the dataset's simulator states are the ones it
  /// was labelled from could not be checked.
  bool states_unchecked = false;
  label_counts counts;
  double seconds = 0;
};

struct label_run_result {
  preference_dataset preferences;  ///< the labelled pairs, in pair order
  label_run_summary summary;
  /// The latest record per pair (index k), empty for pairs never answered.
  std::vector<std::optional<store_record>> latest;
};

// ------------------------------------------------------------------------------------------

namespace detail {

/// The teacher's generator for pair k, attempt a: attempt 0 is
/// `rng::stream(seed, k)` exactly; a retry gets an independent stream, so a
/// seeded failure is not bound to repeat.
inline rng pair_stream(std::uint64_t seed, index k, int attempt) {
  std::uint64_t s = seed;
  if (attempt > 0) {
    std::uint64_t x = static_cast<std::uint64_t>(attempt) * 0xD1B54A32D192ED03ull;
    s ^= splitmix64(x);
  }
  return rng::stream(s, static_cast<std::uint64_t>(k));
}

inline std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", v);
  return buf;
}

template <Real Scalar>
nlohmann::json dataset_settings(const trajectory_dataset<Scalar>& ds, const std::string& path) {
  const auto raw = const_cast<trajectory_dataset<Scalar>&>(ds).raw();
  std::uint32_t c = 0;
  auto add = [&c](const auto& v) { c = crc32c_update(c, v.data(), v.size() * sizeof(v[0])); };
  add(*raw.observations);
  add(*raw.actions);
  add(*raw.rewards);
  add(*raw.offsets);
  // the states separately, so that a store made before they were fingerprinted
  // (its dataset entry has no "states_crc32c") still compares the rest (see
  // `run_labelling_with`)
  std::uint32_t cs = 0;
  cs = crc32c_update(cs, raw.states->data(), raw.states->size() * sizeof(double));
  nlohmann::json j;
  j["path"] = path;
  j["episodes"] = ds.episode_count();
  j["steps"] = ds.step_count();
  j["observation_dim"] = ds.observation_dim();
  j["action_dim"] = ds.action_dim();
  j["scalar"] = sizeof(Scalar) == 4 ? "float32" : "float64";
  j["crc32c"] = hex32(c);
  j["state_dim"] = ds.state_dim();
  j["states_crc32c"] = hex32(cs);
  return j;
}

/// Leaves that differ between `a` (the store) and `b` (this run), as "key: old
/// vs new" lines.
inline void diff_settings(const nlohmann::json& a, const nlohmann::json& b,
                          const std::string& prefix,
                          std::vector<std::pair<std::string, std::string>>& out) {
  if (a.is_object() && b.is_object()) {
    std::map<std::string, int> keys;
    for (auto it = a.begin(); it != a.end(); ++it) keys[it.key()] |= 1;
    for (auto it = b.begin(); it != b.end(); ++it) keys[it.key()] |= 2;
    for (const auto& [k, where] : keys) {
      const std::string key = prefix.empty() ? k : prefix + "." + k;
      // informational: moving the data is fine, and N may grow or shrink (pair
      // k does not depend on N; a sampler whose pairs do, like CPL's layout,
      // carries N in its name)
      if (key == "dataset.path" || key == "pairs") continue;
      if (where != 3)
        out.push_back({key, (where & 1 ? a[k].dump() : std::string("(absent)")) +
                                " in the store, " +
                                (where & 2 ? b[k].dump() : std::string("(absent)")) + " now"});
      else
        diff_settings(a[k], b[k], key, out);
    }
    return;
  }
  if (a != b) out.push_back({prefix, a.dump() + " in the store, " + b.dump() + " now"});
}

/// Thread-safe at compile time (`static constexpr bool thread_safe`), or at run
/// time for a type-erased teacher (`bool thread_safe() const`, as `any_teacher`
/// has).
template <class T>
bool thread_safe_now(const T& t) {
  if constexpr (is_thread_safe_teacher<T>)
    return true;
  else if constexpr (requires {
                       { t.thread_safe() } -> std::convertible_to<bool>;
                     })
    return t.thread_safe();
  else
    return false;
}

inline std::int64_t unix_ms_now() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace detail

/// The settings a run records in its store header and compares on resume.
template <Real Scalar, class Sampler, FrameSelector F, class T>
nlohmann::json label_run_settings(const trajectory_dataset<Scalar>& ds, const Sampler& sampler,
                                  const F& frames, const T& teacher, const label_run_options& opt) {
  nlohmann::json s;
  s["dataset"] = detail::dataset_settings(ds, opt.dataset_path);
  s["sampler"] = std::string(sampler.name());
  s["frame_selector"] = std::string(frames.name());
  s["teacher"] = std::string(teacher.name());
  s["seed"] = opt.seed;
  s["pairs"] = opt.pairs;
  if (!opt.extra_settings.empty()) s["extra"] = opt.extra_settings;
  return s;
}

namespace detail {

/// The segments of every work item, made up front: views are cheap and need no
/// thread.
template <Real Scalar>
class view_source {
 public:
  using segment_type = segment_view<Scalar>;
  view_source(const trajectory_dataset<Scalar>& ds) : ds_(&ds) {}
  void start(const std::vector<pair_ref>& pairs) {
    for (const auto& p : pairs)
      views_.emplace_back(segment_type(*ds_, p.first), segment_type(*ds_, p.second));
  }
  std::pair<segment_type, segment_type>& get(std::size_t i) { return views_[i]; }
  void release(std::size_t) noexcept {}
  std::string mode_suffix() const { return {}; }

 private:
  const trajectory_dataset<Scalar>* ds_;
  std::deque<std::pair<segment_type, segment_type>> views_;
};

/// Renders the selected frames of every work item on `threads()` worker
/// threads, each with its own renderer (GL contexts are per thread), at most
/// `window` items ahead of the highest item asked for, so images are ready
/// before the network wants them and memory stays bounded. A finished item is
/// released (its frames freed). If the teacher has `prepare(rendered_segment&)
/// const`, it runs here too (e.g. composing and PNG-encoding what it sends).
template <Real Scalar, class Renderer, FrameSelector F, class T>
class render_source {
 public:
  using segment_type = rendered_segment<Scalar>;
  render_source(const trajectory_dataset<Scalar>& ds, const Renderer& r, const F& frames,
                const T& teacher, std::size_t window)
      : ds_(&ds),
        renderer_(&r),
        frames_(&frames),
        teacher_(&teacher),
        window_(std::max<std::size_t>(window, 1)) {}
  render_source(const render_source&) = delete;
  ~render_source() {
    {
      std::lock_guard lk(m_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }

  void start(const std::vector<pair_ref>& pairs) {
    pairs_ = pairs;
    slots_.resize(pairs.size());
    errors_.resize(pairs.size());
    const auto n =
        std::min<std::size_t>(static_cast<std::size_t>(std::max<index>(renderer_->threads(), 1)),
                              std::max<std::size_t>(pairs.size(), 1));
    for (std::size_t t = 0; t < n; ++t) threads_.emplace_back([this] { loop(); });
  }

  /// Blocks until item i is rendered; rethrows its rendering error.
  std::pair<segment_type, segment_type>& get(std::size_t i) {
    std::unique_lock lk(m_);
    if (i + 1 > asked_) {
      asked_ = i + 1;
      cv_.notify_all();
    }
    cv_.wait(lk, [&] { return slots_[i] != nullptr || errors_[i] != nullptr; });
    if (errors_[i]) std::rethrow_exception(errors_[i]);
    return *slots_[i];
  }
  void release(std::size_t i) {
    std::unique_ptr<std::pair<segment_type, segment_type>> gone;
    std::lock_guard lk(m_);
    gone = std::move(slots_[i]);
  }
  std::string mode_suffix() const { return ", render(" + std::to_string(threads_.size()) + ")"; }

 private:
  void loop() {
    std::optional<decltype(renderer_->make_worker())> worker;
    for (;;) {
      std::size_t i;
      {
        std::unique_lock lk(m_);
        cv_.wait(lk, [&] { return stop_ || next_ >= pairs_.size() || next_ < asked_ + window_; });
        if (stop_ || next_ >= pairs_.size()) return;
        i = next_++;
      }
      std::unique_ptr<std::pair<segment_type, segment_type>> item;
      std::exception_ptr err;
      try {
        if (!worker) worker.emplace(renderer_->make_worker());
        auto one = [&](const segment_ref& ref) {
          segment_view<Scalar> v(*ds_, ref);
          auto steps = frames_->select(v.length());
          auto images = (*worker)(v, steps);
          segment_type s(v, std::move(steps), std::move(images));
          if constexpr (requires { teacher_->prepare(s); }) teacher_->prepare(s);
          return s;
        };
        auto a = one(pairs_[i].first);
        auto b = one(pairs_[i].second);
        item = std::make_unique<std::pair<segment_type, segment_type>>(std::move(a), std::move(b));
      } catch (...) {
        err = std::current_exception();
      }
      std::lock_guard lk(m_);
      slots_[i] = std::move(item);
      errors_[i] = err;
      cv_.notify_all();
    }
  }

  const trajectory_dataset<Scalar>* ds_;
  const Renderer* renderer_;
  const F* frames_;
  const T* teacher_;
  std::size_t window_;
  std::vector<pair_ref> pairs_;
  std::vector<std::unique_ptr<std::pair<segment_type, segment_type>>> slots_;
  std::vector<std::exception_ptr> errors_;
  std::mutex m_;
  std::condition_variable cv_;
  std::size_t next_ = 0, asked_ = 0;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

/// The non-template half of `resume_run`: compares the store's settings with
/// `settings` (throwing usage_error naming each that differs) and sizes `out`
/// and `next_attempt`.
inline void resume_settings(label_store& store, const label_run_options& opt,
                            const nlohmann::json& settings, label_run_result& out,
                            std::vector<int>& next_attempt) {
  {
    // a store from before the states were fingerprinted: its answers are bound
    // to the rest of the dataset (observations, actions, rewards, episodes),
    // which is compared; the states cannot be, and the summary says so (the
    // program prints it)
    nlohmann::json now = settings;
    const auto& stored = store.settings();
    if (stored.contains("dataset") && stored["dataset"].is_object() &&
        !stored["dataset"].contains("states_crc32c") && now.contains("dataset")) {
      now["dataset"].erase("states_crc32c");
      now["dataset"].erase("state_dim");
      out.summary.states_unchecked = true;
    }
    std::vector<std::pair<std::string, std::string>> diffs;
    detail::diff_settings(stored, now, "", diffs);
    if (!diffs.empty()) {
      std::string what = "the label store " + opt.store.string() + " was made with other settings:";
      for (const auto& [k, v] : diffs) what += "\n  " + k + ": " + v;
      what += "\nresume with the store's settings, or label into a new store";
      throw usage_error(diffs.front().first, what);
    }
  }
  const auto N = static_cast<std::size_t>(opt.pairs);
  out.latest.resize(N);
  next_attempt.assign(N, 0);
  out.summary.pairs = opt.pairs;
  out.summary.truncated_bytes = store.truncated_bytes();
}

/// Checks stored record i (of `store.contents()`) against the attempt sequence
/// and `expected` (the sampler's pair for its index, or nullptr for a pair >=
/// N) and takes it into `out`.
inline void resume_record(const label_store& store, const label_run_options& opt, std::size_t i,
                          const pair_ref* expected, label_run_result& out,
                          std::vector<int>& next_attempt) {
  const auto& old = store.contents();
  const auto& r = old.records[i];
  const std::string file = opt.store.string();
  const std::string where = "record at byte offset " + std::to_string(old.offsets[i]);
  if (r.pair_index < 0)
    throw data_error(file, "pair", where + ": negative pair " + std::to_string(r.pair_index));
  if (r.pair_index >= opt.pairs) {  // labelled by a run with a larger N: kept,
                                    // not part of this one
    ++out.summary.beyond;
    return;
  }
  const auto k = static_cast<std::size_t>(r.pair_index);
  if (!(r.pair == *expected))
    throw data_error(file, "pair",
                     where + ": pair " + std::to_string(k) + " is not the pair the sampler gives");
  if (r.attempt != next_attempt[k] || (out.latest[k] && out.latest[k]->result.ok()))
    throw data_error(file, "attempt",
                     where + ": pair " + std::to_string(k) + " attempt " +
                         std::to_string(r.attempt) + " out of sequence (expected " +
                         std::to_string(next_attempt[k]) + ", or none after a label)");
  next_attempt[k] = r.attempt + 1;
  out.latest[k] = r;
}

inline void count_resumed(label_run_result& out) {
  for (const auto& l : out.latest)
    if (l) (l->result.ok() ? out.summary.resumed_labels : out.summary.resumed_failures) += 1;
}

/// Reads what a store holds for a run before anything is asked: compares its
/// settings with `settings` (throwing usage_error naming each that differs),
/// checks every record against the sampler and the attempt sequence, and fills
/// `out.latest`, `next_attempt` (per pair) and the summary's resumed counts.
/// Shared by the online run and the Batch API's (http/batch.hpp).
template <Real Scalar, class Sampler>
void resume_run(label_store& store, const label_run_options& opt, const nlohmann::json& settings,
                const Sampler& sampler, const trajectory_dataset<Scalar>& ds, label_run_result& out,
                std::vector<int>& next_attempt) {
  resume_settings(store, opt, settings, out, next_attempt);
  const auto& records = store.contents().records;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const index k = records[i].pair_index;
    if (k >= 0 && k < opt.pairs) {
      const pair_ref expected = sampler.pair(ds, k);
      resume_record(store, opt, i, &expected, out, next_attempt);
    } else {
      resume_record(store, opt, i, nullptr, out, next_attempt);
    }
  }
  count_resumed(out);
}

/// The labelled pairs of `out.latest` as the run's preference dataset, with the
/// summary's final counts (labelled, failed, unasked, label counts).
inline void collect_preferences(label_run_result& out, const label_run_options& opt,
                                const nlohmann::json& settings) {
  auto& sum = out.summary;
  sum.labelled = sum.failed = sum.unasked = 0;
  for (const auto& l : out.latest) {
    if (!l) {
      ++sum.unasked;
      continue;
    }
    if (!l->result.ok()) {
      ++sum.failed;
      continue;
    }
    ++sum.labelled;
    out.preferences.records.push_back({l->pair, *l->result.value, l->teacher, l->result.raw});
  }
  out.preferences.source_dataset = opt.dataset_path;
  out.preferences.settings_json = settings.dump();
  sum.counts = out.preferences.counts();
}

/// One unit of a run's work: pair k's attempt, and its segments' references.
struct label_work_item {
  index k;
  int attempt;
  pair_ref pair;
};

/// The non-template part of a labelling run (`run_labelling_with` is the thin
/// template over it): the store, the resumed state, the work list, records on
/// their way to the store, the counts, the callbacks, the stop conditions and
/// the three ways of asking (serial, threads, async). Compiled once, whatever
/// the teacher, sampler, scalar or segment source; the template's per-pair work
/// (the teacher's call, the segments) calls it directly, and the only
/// type-erased calls into the template are made once per run (`run_threads`'
/// worker loop, one per thread) and, for a teacher with `stop_reason()`, once
/// per record (where a store fsync is paid too).
class label_run_engine {
 public:
  label_run_engine(const label_run_options& opt, const label_run_callbacks& cb,
                   const nlohmann::json& settings)
      : opt_(opt),
        cb_(cb),
        settings_(settings),
        t0_(std::chrono::steady_clock::now()),
        store_(label_store::open_or_create(opt.store, settings, opt.store_durability)) {}

  label_store& store() noexcept { return store_; }
  label_run_result& out() noexcept { return out_; }
  std::vector<int>& next_attempt() noexcept { return next_attempt_; }
  const std::vector<label_work_item>& work() const noexcept { return work_; }

  /// After the resume: refuses a store with uncollected batch jobs, lists the
  /// work (never-asked pairs, then, with `retry_failed`, failed ones;
  /// `pair_of(k)` is the sampler's pair k) and returns the work's pairs, for
  /// the segment source.
  template <class PairOf>
  std::vector<pair_ref> plan(PairOf&& pair_of) {
    if (const auto open = open_batch_jobs(store_.contents()); !open.empty())
      throw usage_error("batch-api",
                        "the label store " + opt_.store.string() + " has " +
                            std::to_string(open.size()) +
                            " Gemini batch job(s) not yet collected (the first: " + open.front() +
                            "); rerun with --batch-api to collect their answers first");
    const auto N = static_cast<std::size_t>(opt_.pairs);
    prog_.total = opt_.pairs;
    prog_.labelled = out_.summary.resumed_labels;
    prog_.failed = out_.summary.resumed_failures;
    for (std::size_t k = 0; k < N; ++k) {
      const auto& l = out_.latest[k];
      if (!l || (opt_.retry_failed && !l->result.ok()))
        work_.push_back({static_cast<index>(k), next_attempt_[k], pair_of(static_cast<index>(k))});
    }
    prog_.to_ask = static_cast<index>(work_.size());
    std::vector<pair_ref> pairs;
    pairs.reserve(work_.size());
    for (const auto& w : work_) pairs.push_back(w.pair);
    return pairs;
  }

  void set_teacher(std::string name, std::function<std::string()> stop_reason) {
    teacher_name_ = std::move(name);
    stop_reason_ = std::move(stop_reason);
  }

  /// The teacher's generator for work item i.
  rng stream(std::size_t i) const {
    return detail::pair_stream(opt_.seed, work_[i].k, work_[i].attempt);
  }

  store_record make_record(std::size_t i, teacher_result r, double measured) const {
    const auto& w = work_[i];
    store_record rec;
    rec.pair_index = w.k;
    rec.attempt = w.attempt;
    rec.pair = w.pair;
    if (r.latency_seconds <= 0) r.latency_seconds = measured;
    rec.result = std::move(r);
    rec.teacher = teacher_name_;
    rec.unix_ms = detail::unix_ms_now();
    return rec;
  }

  /// A request is about to be made: it counts as outstanding until its record
  /// is durable.
  void begin_request() {
    std::lock_guard lk(m_);
    ++outstanding_;
  }

  /// Hands a finished request's record to the store; its acknowledgement comes
  /// back as an event this thread consumes.
  void to_store(store_record rec) {
    auto shared = std::make_shared<store_record>(std::move(rec));
    auto acknowledged = [this, shared](std::uint64_t, std::exception_ptr e) {
      std::lock_guard lk(m_);
      events_.push_back({std::move(*shared), e});
      --outstanding_;
      cv_.notify_all();
    };
    try {
      store_.append_async(*shared, acknowledged);
    } catch (...) {
      acknowledged(0, std::current_exception());
    }
  }

  /// The blocking form for worker threads: returns once the record is durable.
  void to_store_and_wait(store_record rec) {
    std::promise<void> p;
    auto f = p.get_future();
    auto shared = std::make_shared<store_record>(std::move(rec));
    auto acknowledged = [this, shared, &p](std::uint64_t, std::exception_ptr e) {
      {
        std::lock_guard lk(m_);
        events_.push_back({std::move(*shared), e});
        --outstanding_;
        cv_.notify_all();
      }
      p.set_value();
    };
    try {
      store_.append_async(*shared, acknowledged);
    } catch (...) {
      acknowledged(0, std::current_exception());
    }
    f.wait();
  }

  void start_progress() {
    if (cb_.on_progress) cb_.on_progress(prog_);
  }

  bool failed() const noexcept { return failure_ != nullptr; }

  // ---- serial: one request at a time
  void begin_serial() { out_.summary.mode = "serial"; }
  /// After `to_store` of the serial run's request: waits for its
  /// acknowledgement.
  void wait_serial_ack() {
    const auto seen = static_cast<std::size_t>(prog_.asked);
    drain_until([&] { return failure_ || static_cast<std::size_t>(prog_.asked) > seen; });
  }

  // ---- threads: `threads` workers each running `worker` once (it takes items
  // with `next_item` until there are none or `stop_requested`)
  void run_threads(std::size_t threads, const std::function<void()>& worker) {
    out_.summary.mode = "threads(" + std::to_string(opt_.max_in_flight) + ")";
    std::atomic<std::size_t> finished{0};
    std::vector<std::thread> pool;
    for (std::size_t t = 0; t < threads; ++t)
      pool.emplace_back([&] {
        worker();
        finished.fetch_add(1);
        std::lock_guard lk(m_);
        cv_.notify_all();
      });
    drain_until([&] {
      if (failure_) stop_.store(true);
      return finished.load() == threads;
    });
    for (auto& th : pool) th.join();
  }
  bool stop_requested() const noexcept { return stop_.load(); }
  std::size_t next_item() noexcept { return next_atomic_.fetch_add(1); }

  // ---- async: up to max_in_flight submissions outstanding
  void begin_async() { out_.summary.mode = "async(" + std::to_string(opt_.max_in_flight) + ")"; }
  /// The next item to submit (counted as outstanding), after consuming the
  /// answers that came back; false once nothing is left to submit and nothing
  /// is outstanding. Answers are consumed before each burst of submissions, so
  /// a stop takes effect before more is sent.
  bool next_async(std::size_t& i) {
    const auto K = static_cast<std::size_t>(opt_.max_in_flight);
    std::unique_lock lk(m_);
    auto can_submit = [&] { return next_ < work_.size() && outstanding_ < K && !failure_; };
    for (;;) {
      if (!in_burst_) consume_queued(lk);
      if (can_submit()) {
        in_burst_ = true;
        i = next_++;
        ++outstanding_;
        return true;
      }
      in_burst_ = false;
      if (outstanding_ == 0) return false;
      cv_.wait(lk, [&] { return !events_.empty() || can_submit() || outstanding_ == 0; });
    }
  }

  /// After the requests: flushes the store, consumes what is left, rethrows the
  /// run's failure, and gives the result.
  label_run_result finish(const std::string& mode_suffix) {
    try {
      store_.flush();
    } catch (...) {
      if (!failure_) failure_ = std::current_exception();
    }
    drain_until([] { return true; });
    if (failure_) std::rethrow_exception(failure_);
    auto& sum = out_.summary;
    collect_preferences(out_, opt_, settings_);
    sum.asked = prog_.asked;
    sum.retried = prog_.retried;
    sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    sum.mode += mode_suffix;
    return std::move(out_);
  }

 private:
  struct event {
    store_record rec;
    std::exception_ptr err;
  };

  void consume(event& e) {
    auto& sum = out_.summary;
    if (e.err) {
      if (!failure_) failure_ = e.err;
      return;
    }
    const auto k = static_cast<std::size_t>(e.rec.pair_index);
    const bool was_failed = out_.latest[k].has_value();
    if (was_failed) --prog_.failed, ++prog_.retried;
    ++prog_.asked;
    if (e.rec.result.ok()) {
      ++prog_.labelled;
      ++sum.new_labels;
      if (was_failed) ++sum.retried_ok;
      failures_in_a_row_ = 0;
    } else {
      ++prog_.failed;
      ++sum.new_failures;
      if (opt_.max_failures_in_a_row > 0 && ++failures_in_a_row_ >= opt_.max_failures_in_a_row &&
          !failure_)
        failure_ = std::make_exception_ptr(
            error("stopped labelling after " + std::to_string(failures_in_a_row_) +
                  " failed requests in a row (the teacher looks broken); the last: " +
                  e.rec.result.error + ". Every answer so far is in " + opt_.store.string() +
                  "; fix the teacher and rerun with --retry-failed"));
    }
    out_.latest[k] = e.rec;
    // a teacher that knows no later request can succeed (an invalid key, a
    // daily quota, a cost cap) says why: stop asking, keep what is in flight
    if (stop_reason_ && !failure_) {
      const std::string why = stop_reason_();
      if (!why.empty())
        failure_ =
            std::make_exception_ptr(error("plare: stopped labelling: " + why +
                                          ". Every answer so far is in " + opt_.store.string()));
    }
    prog_.elapsed_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    // a callback that throws stops the run: nothing new is asked, what is in
    // flight is still recorded, then the exception comes out of run_labelling
    try {
      if (cb_.on_record) cb_.on_record(e.rec);
      if (cb_.on_progress) cb_.on_progress(prog_);
    } catch (...) {
      if (!failure_) failure_ = std::current_exception();
    }
  }

  // consumes every queued answer; `lk` holds `m_` and is released while each
  // one is consumed
  void consume_queued(std::unique_lock<std::mutex>& lk) {
    while (!events_.empty()) {
      event e = std::move(events_.front());
      events_.pop_front();
      lk.unlock();
      consume(e);
      lk.lock();
    }
  }

  template <class Done>
  void drain_until(Done&& done) {
    std::unique_lock lk(m_);
    for (;;) {
      consume_queued(lk);
      if (done()) return;
      cv_.wait(lk);
    }
  }

  const label_run_options& opt_;
  const label_run_callbacks& cb_;
  const nlohmann::json& settings_;
  std::chrono::steady_clock::time_point t0_;
  label_store store_;
  label_run_result out_;
  std::vector<int> next_attempt_;
  label_run_progress prog_;
  std::vector<label_work_item> work_;
  std::string teacher_name_;
  std::function<std::string()> stop_reason_;
  // durable records come back here; only the run's thread consumes them
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<event> events_;
  std::exception_ptr failure_;
  // requests asked but not yet durable, which is what a crash can lose: kept <=
  // max_in_flight
  std::size_t outstanding_ = 0;  // guarded by m_
  index failures_in_a_row_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<std::size_t> next_atomic_{0};
  std::size_t next_ = 0;  // async, guarded by m_
  bool in_burst_ = false;
};

/// The thin template over `label_run_engine`: the sampler's pairs, the
/// segments, the teacher's calls. Compiled once per (scalar, sampler, teacher,
/// segment source).
template <Real Scalar, class Sampler, class T, class Source>
label_run_result run_labelling_with(const trajectory_dataset<Scalar>& ds, const Sampler& sampler,
                                    T& teacher, const label_run_options& opt,
                                    const label_run_callbacks& cb, const nlohmann::json& settings,
                                    Source& source) {
  using seg = typename Source::segment_type;
  label_run_engine run(opt, cb, settings);
  resume_run(run.store(), opt, settings, sampler, ds, run.out(), run.next_attempt());
  // segments live in the source until their request is finished (an async
  // teacher reads them later)
  source.start(run.plan([&](index k) { return sampler.pair(ds, k); }));
  std::function<std::string()> stop_reason;
  if constexpr (requires {
                  { teacher.stop_reason() } -> std::convertible_to<std::string>;
                })
    stop_reason = [&teacher] { return std::string(teacher.stop_reason()); };
  run.set_teacher(teacher.name(), std::move(stop_reason));

  auto call_teacher = [&](std::size_t i) {
    rng g = run.stream(i);
    const auto c0 = std::chrono::steady_clock::now();
    teacher_result r;
    try {
      auto& v = source.get(i);
      r = teacher.label(v.first, v.second, g);
    } catch (const std::exception& e) {
      r = teacher_result::failure(std::string("teacher threw: ") + e.what());
    }
    source.release(i);
    return run.make_record(
        i, std::move(r),
        std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count());
  };

  run.start_progress();
  const auto K = static_cast<std::size_t>(opt.max_in_flight);
  const std::size_t n = run.work().size();
  if constexpr (AsyncTeacher<T, seg>) {
    run.begin_async();
    std::size_t i;
    while (run.next_async(i)) {
      const auto c0 = std::chrono::steady_clock::now();
      auto done = [&run, &source, i, c0](teacher_result r) {
        const double dt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
        source.release(i);
        run.to_store(run.make_record(i, std::move(r),
                                     dt));  // outstanding drops when durable
      };
      try {
        auto& v = source.get(i);
        teacher.submit(v.first, v.second, run.stream(i), done);
      } catch (const std::exception& e) {
        done(teacher_result::failure(std::string("teacher threw: ") + e.what()));
      }
    }
  } else if (detail::thread_safe_now(teacher)) {
    run.run_threads(std::min(K, n), [&] {
      for (;;) {
        if (run.stop_requested()) break;
        const std::size_t i = run.next_item();
        if (i >= n) break;
        run.begin_request();
        run.to_store_and_wait(call_teacher(i));
      }
    });
  } else {
    run.begin_serial();
    for (std::size_t i = 0; i < n && !run.failed(); ++i) {
      run.begin_request();
      run.to_store(call_teacher(i));
      // one outstanding request: wait for its acknowledgement before the next
      run.wait_serial_ack();
    }
  }
  return run.finish(source.mode_suffix());
}

inline void check_run_options(const label_run_options& opt) {
  detail::require(opt.pairs > 0, "pairs", "must be positive, got " + std::to_string(opt.pairs));
  detail::require(opt.max_in_flight >= 1, "max-in-flight",
                  "must be >= 1, got " + std::to_string(opt.max_in_flight));
  detail::require(!opt.store.empty(), "store", "a label store path is needed");
}

}  // namespace detail

/// Labels pairs 0..N-1 of `sampler` with `teacher`, resuming the store at
/// `opt.store`.
///
/// Concurrency: an `AsyncTeacher` gets up to `max_in_flight` submissions
/// outstanding from this thread; a thread-safe teacher (at compile time, or
/// `any_teacher` wrapping one) gets `max_in_flight` worker threads calling
/// `label`; any other teacher is called serially. "In flight" counts a request
/// until its record is durable, so a crash loses at most `max_in_flight`
/// answers. In every case the store has one writer thread and this thread alone
/// updates the counts and calls the callbacks.
///
/// @throws usage_error if the store was made with other settings (naming each
/// that differs),
///         data_error / store_corruption if the store is damaged or
///         inconsistent with the sampler, the store's write error if a record
///         could not be made durable.
///
/// Unconstrained on purpose: a sampler, frame selector or teacher that misses a
/// requirement gets one `static_assert` sentence saying what to add
/// (cpp-style 4.5), not a note tree.
template <Real Scalar, class Sampler, class F, class T>
label_run_result run_labelling(const trajectory_dataset<Scalar>& ds, const Sampler& sampler,
                               const F& frames, T& teacher, const label_run_options& opt,
                               const label_run_callbacks& cb = {}) {
  static_assert(check_pair_sampler<Sampler, Scalar>());
  static_assert(check_frame_selector<F>());
  static_assert(check_teacher<T, segment_view<Scalar>>());
  if constexpr (PairSampler<Sampler, Scalar> && FrameSelector<F> &&
                Teacher<T, segment_view<Scalar>>) {
    detail::check_run_options(opt);
    const auto settings = plare::io::label_run_settings(ds, sampler, frames, teacher, opt);
    detail::view_source<Scalar> source(ds);
    return detail::run_labelling_with(ds, sampler, teacher, opt, cb, settings, source);
  } else {
    return {};  // not reached: a check above failed
  }
}

/// The same for a teacher that looks at images (a VLM): for every pair it gets
/// two `rendered_segment`s holding the frames `frames` selects, rendered by
/// `renderer` on its own threads ahead of the requests (a bounded window of
/// `max_in_flight` + 2 x threads pairs). The renderer's settings (camera, size)
/// join the stored settings under "render".
template <Real Scalar, class Sampler, FrameSelector F, class R, class T>
requires PairSampler<Sampler, Scalar> && FrameRenderer<R, Scalar> &&
    Teacher<T, rendered_segment<Scalar>>
        label_run_result run_labelling(const trajectory_dataset<Scalar>& ds, const Sampler& sampler,
                                       const F& frames, const R& renderer, T& teacher,
                                       const label_run_options& opt,
                                       const label_run_callbacks& cb = {}) {
  detail::check_run_options(opt);
  auto settings = plare::io::label_run_settings(ds, sampler, frames, teacher, opt);
  settings["render"] = nlohmann::json::parse(renderer.settings());
  const auto window =
      static_cast<std::size_t>(opt.max_in_flight + 2 * std::max<index>(renderer.threads(), 1));
  detail::render_source<Scalar, R, F, T> source(ds, renderer, frames, teacher, window);
  return detail::run_labelling_with(ds, sampler, teacher, opt, cb, settings, source);
}

}  // namespace io
PLARE_END_NAMESPACE

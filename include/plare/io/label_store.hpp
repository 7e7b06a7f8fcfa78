// SPDX-License-Identifier: MIT
/// @file io/label_store.hpp
/// @brief The label store: an append-only, checksummed, crash-safe log of finished pairs.
///
/// Why a record log and not SQLite. The store has exactly one writer, never updates or deletes,
/// and is read whole at start-up; what it must guarantee is "an acknowledged record survives
/// `kill -9` and power loss, a torn tail is dropped, a corrupted byte is an error naming its
/// offset". A log with a per-record CRC-32C gives exactly that in ~300 lines with no new
/// dependency, and it can say *where* damage is (byte offset), which SQLite's "database disk
/// image is malformed" cannot. Group commit (one writer thread, one `fdatasync` for every record
/// that queued up while the previous one ran) makes durable appends cheap under concurrency,
/// which is what a pool of slow VLM calls produces. Records are JSON objects: self-describing,
/// greppable, and new fields need no format version bump.
///
/// File layout (little-endian):
///
///     "PLRLOG01"                      8-byte file magic
///     frame*                          the first frame is the header (run settings)
///     frame = u32 'PLRC' | u32 payload_size | u32 crc32c(payload) | u32 crc32c(first 12 bytes)
///             | payload (UTF-8 JSON)
///
/// The frame header has its own checksum so that a damaged size field is reported as corruption
/// instead of looking like a record that runs past the end of the file (a torn tail).
///
/// Besides answers ("label" and "failure" records) a store holds run entries, records that are
/// not answers: the Gemini Batch API's jobs (`batch_submit` before a job is created, `batch_job`
/// with its id once it is, `batch_end` when its answers are filed) and the stage-1 analyses a
/// batch run keeps for its stage-2 job (`batch_analysis`); see http/batch.hpp. A store without
/// them (every store made before them) reads as before.
///
/// Reading rules, at the first frame that is not intact, starting at byte offset p:
/// - fewer than 16 bytes left, or a valid frame header whose payload runs past the end of the file,
///   or only zero bytes left: a torn tail (a write that a crash cut short). Ignored when reading,
///   truncated away when the store is opened for appending. Nothing acknowledged is ever there:
///   an append is acknowledged only after its bytes and the file size are on disk.
/// - anything else (a bad frame checksum, a bad payload checksum, unparseable JSON in a frame
///   whose checksum holds): `store_corruption`, naming the offset. Never silently skipped: a
///   record after the damage may have been acknowledged and paid for.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/label_store.hpp needs the plare::io CMake target (nlohmann-json)"
#endif

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/core/label.hpp"
#include "plare/core/segment.hpp"
#include "plare/io/json_number.hpp"
#include "plare/label/crc32c.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// One finished request: the pair, and the teacher's label or failure with its raw answer and
/// costs.
struct store_record {
  index pair_index = 0;  ///< position of the pair in the run (its rng stream)
  int attempt = 0;       ///< 0: first ask; k: the k-th retry of a failed pair
  pair_ref pair;
  teacher_result result;
  std::string teacher;       ///< the teacher's name with its settings
  std::int64_t unix_ms = 0;  ///< wall-clock time the answer arrived (informational)
};

/// How hard an append works before it returns.
enum class durability {
  /// `fdatasync` before acknowledging: survives kill -9 and power loss (the default).
  sync,
  /// written to the page cache only: survives kill -9 of the process, not a power cut. For
  /// throw-away runs and benchmarks.
  process_crash,
};

/// A corrupted store: `offset()` is the byte offset of the damaged frame, `size()` its extent.
class store_corruption : public data_error {
 public:
  store_corruption(const std::string& file, std::uint64_t offset, std::uint64_t size,
                   const std::string& what)
      : data_error(file, "record",
                   "corrupted frame at byte offset " + std::to_string(offset) +
                       (size ? " (bytes " + std::to_string(offset) + ".." +
                                   std::to_string(offset + size - 1) + ")"
                             : std::string()) +
                       ": " + what),
        offset_(offset),
        size_(size) {}
  std::uint64_t offset() const noexcept { return offset_; }
  std::uint64_t size() const noexcept { return size_; }

 private:
  std::uint64_t offset_, size_;
};

/// What a store holds, as read from disk.
struct store_contents {
  nlohmann::json settings;                   ///< the header record's run settings
  std::vector<store_record> records;         ///< in append order
  std::vector<std::uint64_t> offsets;        ///< byte offset of each record's frame
  std::vector<nlohmann::json> entries;       ///< run entries (not answers), in append order
  std::vector<std::uint64_t> entry_offsets;  ///< byte offset of each entry's frame
  std::uint64_t valid_bytes = 0;             ///< end of the last intact frame
  std::uint64_t torn_bytes = 0;              ///< bytes after it (a torn tail), 0 if none
};

namespace detail {

inline constexpr char store_magic[8] = {'P', 'L', 'R', 'L', 'O', 'G', '0', '1'};
inline constexpr std::uint32_t frame_magic = 0x43524C50u;  // "PLRC" little-endian
inline constexpr std::size_t frame_header_size = 16;
/// Larger payloads are refused when writing and reported as corruption when reading.
inline constexpr std::uint32_t max_payload = 64u << 20;

inline void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
}
inline std::uint32_t get_u32(const char* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

/// Appends one frame around `payload` to `out`.
inline void append_frame(std::string& out, const std::string& payload) {
  if (payload.size() > max_payload)
    throw error("label store record of " + std::to_string(payload.size()) +
                " bytes is larger than the " + std::to_string(max_payload) + "-byte limit");
  const auto start = out.size();
  put_u32(out, frame_magic);
  put_u32(out, static_cast<std::uint32_t>(payload.size()));
  put_u32(out, crc32c(payload));
  put_u32(out, crc32c(out.data() + start, 12));
  out += payload;
}

/// The types of run entries (records that are not answers; see the file comment).
inline bool is_entry_type(const std::string& type) {
  return type == "batch_submit" || type == "batch_job" || type == "batch_end" ||
         type == "batch_analysis";
}

inline std::string dump_json(const nlohmann::json& j) {
  // replace, not throw: a VLM answer cut at max_tokens may end inside a UTF-8 sequence
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

inline nlohmann::json segment_to_json(const segment_ref& s) {
  return {s.episode, s.start, s.length};
}

inline nlohmann::json record_to_json(const store_record& r) {
  nlohmann::json j;
  j["type"] = r.result.ok() ? "label" : "failure";
  j["pair"] = r.pair_index;
  j["attempt"] = r.attempt;
  j["first"] = segment_to_json(r.pair.first);
  j["second"] = segment_to_json(r.pair.second);
  if (r.result.ok())
    j["label"] = r.result.value->code();
  else
    j["error"] = r.result.error;
  j["teacher"] = r.teacher;
  j["raw"] = r.result.raw;
  j["latency_s"] = r.result.latency_seconds;
  if (r.result.input_tokens >= 0) j["input_tokens"] = r.result.input_tokens;
  if (r.result.output_tokens >= 0) j["output_tokens"] = r.result.output_tokens;
  j["unix_ms"] = r.unix_ms;
  return j;
}

/// A record that parses as JSON but is not a valid record; caught by `parse_store`, which names
/// the file and offset (so the message gets its context once).
struct bad_record : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline segment_ref segment_from_json(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != 3) throw bad_record("a segment is [episode, start, length]");
  return {json_as<index>(j[0]), json_as<index>(j[1]), json_as<index>(j[2])};
}

/// `j[key]` as T, its key named in the error (json_as: integers range-checked).
template <class T>
T record_field(const nlohmann::json& j, const char* key) {
  try {
    return json_as<T>(j.at(key));
  } catch (const json_value_error& e) {
    throw bad_record(std::string("'") + key + "' " + e.what());
  }
}
template <class T>
T record_field_or(const nlohmann::json& j, const char* key, T fallback) {
  return j.contains(key) ? record_field<T>(j, key) : fallback;
}

inline store_record record_from_json(const nlohmann::json& j) {
  store_record r;
  r.pair_index = record_field<index>(j, "pair");
  r.attempt = record_field<int>(j, "attempt");
  r.pair.first = segment_from_json(j.at("first"));
  r.pair.second = segment_from_json(j.at("second"));
  const auto type = j.at("type").get<std::string>();
  if (type == "label")
    r.result.value = label::from_code(record_field<int>(j, "label"), "label store record");
  else if (type == "failure")
    r.result.error = j.at("error").get<std::string>();
  else
    throw bad_record("unknown record type '" + type + "'");
  r.teacher = j.value("teacher", std::string());
  r.result.raw = j.value("raw", std::string());
  r.result.latency_seconds = record_field_or<double>(j, "latency_s", 0.0);
  r.result.input_tokens = record_field_or<std::int64_t>(j, "input_tokens", -1);
  r.result.output_tokens = record_field_or<std::int64_t>(j, "output_tokens", -1);
  r.unix_ms = record_field_or<std::int64_t>(j, "unix_ms", 0);
  return r;
}

inline std::string errno_text() { return std::strerror(errno); }

/// Owns a file descriptor.
class unique_fd {
 public:
  unique_fd() = default;
  explicit unique_fd(int fd) noexcept : fd_(fd) {}
  unique_fd(unique_fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  unique_fd& operator=(unique_fd&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = std::exchange(o.fd_, -1);
    }
    return *this;
  }
  ~unique_fd() { reset(); }
  void reset() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int get() const noexcept { return fd_; }

 private:
  int fd_ = -1;
};

inline void write_all(int fd, const char* p, std::size_t n, std::uint64_t offset,
                      const std::string& file) {
  while (n > 0) {
    const ssize_t w = ::pwrite(fd, p, n, static_cast<off_t>(offset));
    if (w < 0) {
      if (errno == EINTR) continue;
      throw error(file + ": write failed at byte offset " + std::to_string(offset) + ": " +
                  errno_text());
    }
    p += w;
    n -= static_cast<std::size_t>(w);
    offset += static_cast<std::uint64_t>(w);
  }
}

inline void sync_fd(int fd, const std::string& file) {
  while (::fdatasync(fd) != 0) {
    if (errno == EINTR) continue;
    throw error(file + ": fdatasync failed: " + errno_text());
  }
}

/// fsync of the directory holding `path`: makes a create or rename durable.
inline void sync_parent_dir(const std::filesystem::path& path) {
  auto dir = path.parent_path();
  if (dir.empty()) dir = ".";
  unique_fd d(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (d.get() >= 0) ::fsync(d.get());  // best effort: some filesystems refuse directory fsync
}

inline std::string read_whole(int fd, const std::string& file) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw data_error(file, "", "cannot stat: " + errno_text());
  std::string data(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < data.size()) {
    const ssize_t r = ::pread(fd, data.data() + got, data.size() - got, static_cast<off_t>(got));
    if (r < 0) {
      if (errno == EINTR) continue;
      throw data_error(file, "", "read failed: " + errno_text());
    }
    if (r == 0) break;
    got += static_cast<std::size_t>(r);
  }
  data.resize(got);
  return data;
}

/// Parses a whole store image; see the file comment for the rules.
inline store_contents parse_store(const std::string& data, const std::string& file) {
  store_contents out;
  if (data.size() < sizeof(store_magic) ||
      std::memcmp(data.data(), store_magic, sizeof(store_magic)) != 0)
    throw data_error(file, "magic",
                     "not a plare label store (the file does not start with \"PLRLOG01\")");
  std::uint64_t p = sizeof(store_magic);
  const std::uint64_t size = data.size();
  bool have_header = false;
  std::size_t n = 0;
  while (p < size) {
    const std::uint64_t left = size - p;
    const char* f = data.data() + p;
    auto zero_tail = [&] {
      for (std::uint64_t i = p; i < size; ++i)
        if (data[static_cast<std::size_t>(i)] != 0) return false;
      return true;
    };
    if (left < frame_header_size) break;  // torn inside a frame header
    const std::uint32_t magic = get_u32(f), len = get_u32(f + 4), pcrc = get_u32(f + 8),
                        hcrc = get_u32(f + 12);
    if (magic != frame_magic || crc32c(f, 12) != hcrc) {
      if (zero_tail()) break;  // a crash after the size grew but before the data landed
      throw store_corruption(
          file, p, 0,
          "frame header checksum mismatch (record #" + std::to_string(n) +
              " after the header); the store is damaged, restore it or remove the damaged part");
    }
    if (len > max_payload)
      throw store_corruption(file, p, 0, "frame claims " + std::to_string(len) + " payload bytes");
    if (frame_header_size + len > left) break;  // torn inside the payload
    const std::string payload(f + frame_header_size, len);
    const std::uint32_t got = crc32c(payload);
    if (got != pcrc) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "stored 0x%08x, computed 0x%08x", pcrc, got);
      throw store_corruption(file, p, frame_header_size + len,
                             "payload checksum mismatch (" + std::string(buf) + ")");
    }
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(payload);
    } catch (const std::exception& e) {
      throw store_corruption(file, p, frame_header_size + len,
                             std::string("payload is not JSON: ") + e.what());
    }
    try {
      const auto type = j.at("type").get<std::string>();
      if (!have_header) {
        if (type != "header") throw bad_record("the first record is not the header");
        if (!j.contains("format") || j["format"] != 1)
          throw bad_record("store format " + j.value("format", nlohmann::json()).dump() +
                           " is not 1 (written by a newer plare?)");
        out.settings = j.at("settings");
        have_header = true;
      } else {
        if (type == "header") throw bad_record("a second header record");
        if (is_entry_type(type)) {
          out.entries.push_back(std::move(j));
          out.entry_offsets.push_back(p);
        } else {
          out.records.push_back(record_from_json(j));
          out.offsets.push_back(p);
        }
        ++n;
      }
    } catch (const error& e) {  // e.g. a label code: its text without a second "plare: "
      throw store_corruption(file, p, frame_header_size + len,
                             "bad record: " + std::string(e.message()));
    } catch (const std::exception& e) {  // bad_record, or nlohmann's type and key errors
      throw store_corruption(file, p, frame_header_size + len,
                             std::string("bad record: ") + e.what());
    }
    p += frame_header_size + len;
  }
  if (!have_header)
    throw data_error(file, "header",
                     "the store has no complete header record (" + std::to_string(size) +
                         " bytes); it was never finished being created");
  out.valid_bytes = p;
  out.torn_bytes = size - p;
  return out;
}

}  // namespace detail

/// Reads a store without modifying it (a torn tail is reported in `torn_bytes`, not removed).
/// @throws data_error if the file is missing or not a store, store_corruption if damaged.
inline store_contents read_label_store(const std::filesystem::path& path) {
  detail::unique_fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0)
    throw data_error(path.string(), "", "cannot open label store: " + detail::errno_text());
  return detail::parse_store(detail::read_whole(fd.get(), path.string()), path.string());
}

/// The display names of the store's Batch API jobs whose answers are not all filed yet
/// (a `batch_submit` without its `batch_end`).
inline std::vector<std::string> open_batch_jobs(const store_contents& c) {
  std::vector<std::string> submitted;
  std::map<std::string, int> ended;
  for (const auto& e : c.entries) {
    const std::string type = e.value("type", std::string()),
                      name = e.value("display_name", std::string());
    if (type == "batch_submit") submitted.push_back(name);
    if (type == "batch_end") ended[name] = 1;
  }
  std::vector<std::string> open;
  for (const auto& n : submitted)
    if (!ended.count(n)) open.push_back(n);
  return open;
}

/// The open, appendable store. One instance per file: a second process (or a second instance)
/// opening the same store for writing is refused through an exclusive `flock`, which the kernel
/// drops when the holder dies, so a killed run never leaves a stale lock.
///
/// Appends may come from any thread. Each append is serialised on the caller's thread and queued;
/// one writer thread writes everything queued in one `pwrite`, calls `fdatasync` once, then
/// acknowledges the whole batch (group commit). Acknowledgement order is append order.
class label_store {
 public:
  /// Called once per record when it is durable (`error` null) or could not be written.
  /// Runs on the writer thread: keep it short and never throw.
  using completion = std::function<void(std::uint64_t offset, std::exception_ptr error)>;

  /// Opens `path`, creating it with `settings` if it does not exist. An existing store keeps its
  /// own settings (compare them with `settings()`); a torn tail is truncated away.
  static label_store open_or_create(const std::filesystem::path& path,
                                    const nlohmann::json& settings,
                                    durability d = durability::sync) {
    if (!std::filesystem::exists(path)) create_file(path, settings);
    return label_store(path, d);
  }

  /// Opens an existing store for appending. @throws data_error if it does not exist.
  static label_store open(const std::filesystem::path& path, durability d = durability::sync) {
    return label_store(path, d);
  }

  label_store(label_store&& o) noexcept = delete;
  label_store& operator=(label_store&&) = delete;
  ~label_store() { close(); }

  const std::filesystem::path& path() const noexcept { return path_; }
  /// The run settings in the header.
  const nlohmann::json& settings() const noexcept { return contents_.settings; }
  /// What the store held when it was opened (records appended since are not added here).
  const store_contents& contents() const noexcept { return contents_; }
  /// Bytes of torn tail that opening removed (0 if the last run ended cleanly).
  std::uint64_t truncated_bytes() const noexcept { return truncated_; }

  /// Queues `r`; `done` runs on the writer thread once it is durable. Never blocks on I/O.
  void append_async(const store_record& r, completion done) {
    enqueue(detail::dump_json(detail::record_to_json(r)), std::move(done));
  }

  /// Appends a run entry (an object whose "type" is an entry type: batch_submit, batch_job,
  /// batch_end, batch_analysis) and returns once it is durable; returns its byte offset.
  std::uint64_t append_entry(const nlohmann::json& entry) {
    check_entry(entry);
    std::promise<std::uint64_t> p;
    auto f = p.get_future();
    enqueue(detail::dump_json(entry), [&p](std::uint64_t off, std::exception_ptr e) {
      if (e)
        p.set_exception(e);
      else
        p.set_value(off);
    });
    return f.get();
  }

  /// Queues a run entry; `done` (if any) runs once it is durable. `flush` waits for it.
  void append_entry_async(const nlohmann::json& entry, completion done = {}) {
    check_entry(entry);
    enqueue(detail::dump_json(entry), std::move(done));
  }

 private:
  void check_entry(const nlohmann::json& entry) const {
    if (!entry.is_object() || !entry.contains("type") || !entry["type"].is_string() ||
        !detail::is_entry_type(entry["type"].get<std::string>()))
      throw error("label store " + path_.string() +
                  ": not a run entry: " + detail::dump_json(entry).substr(0, 200));
  }
  void enqueue(std::string payload, completion done) {
    std::string frame;
    frame.reserve(payload.size() + detail::frame_header_size);
    detail::append_frame(frame, payload);
    std::lock_guard lk(m_);
    if (closed_) throw error("label store " + path_.string() + " is closed");
    if (failed_) std::rethrow_exception(failed_);
    queue_.push_back({std::move(frame), std::move(done)});
    ++queued_;
    cv_.notify_one();
  }

 public:
  /// Appends `r` and returns once it is durable; returns its byte offset.
  /// @throws the write or sync error.
  std::uint64_t append(const store_record& r) {
    std::promise<std::uint64_t> p;
    auto f = p.get_future();
    append_async(r, [&p](std::uint64_t off, std::exception_ptr e) {
      if (e)
        p.set_exception(e);
      else
        p.set_value(off);
    });
    return f.get();
  }

  /// Waits until everything queued so far is durable (or failed).
  void flush() {
    std::unique_lock lk(m_);
    const auto target = queued_;
    idle_cv_.wait(lk, [&] { return done_ >= target; });
    if (failed_) std::rethrow_exception(failed_);
  }

  /// Number of records durably appended through this instance.
  std::uint64_t appended() const {
    std::lock_guard lk(m_);
    return done_ok_;
  }

  /// Flushes and stops the writer; idempotent.
  void close() noexcept {
    {
      std::lock_guard lk(m_);
      if (closed_) return;
      closed_ = true;
      cv_.notify_one();
    }
    if (writer_.joinable()) writer_.join();
    fd_.reset();
  }

 private:
  struct pending {
    std::string frame;
    completion done;
  };

  label_store(const std::filesystem::path& path, durability d) : path_(path), durability_(d) {
    const std::string file = path.string();
    fd_ = detail::unique_fd(::open(path.c_str(), O_RDWR | O_CLOEXEC));
    if (fd_.get() < 0)
      throw data_error(file, "", "cannot open label store: " + detail::errno_text());
    if (::flock(fd_.get(), LOCK_EX | LOCK_NB) != 0)
      throw error("label store " + file + " is open for writing by another process (" +
                  detail::errno_text() + ")");
    contents_ = detail::parse_store(detail::read_whole(fd_.get(), file), file);
    end_ = contents_.valid_bytes;
    if (contents_.torn_bytes > 0) {
      // drop the torn tail so new frames follow the last intact one
      if (::ftruncate(fd_.get(), static_cast<off_t>(end_)) != 0)
        throw error(file + ": cannot truncate the torn tail: " + detail::errno_text());
      detail::sync_fd(fd_.get(), file);
      truncated_ = contents_.torn_bytes;
    }
    writer_ = std::thread([this] { writer_loop(); });
  }

  /// Writes magic + header into a private temporary file, syncs it, then `link`s it into place:
  /// a store either exists whole or not at all, and of two runs creating the same store at once
  /// one wins and the other opens the winner's (a `rename` would let the second replace the
  /// first's file under it).
  static void create_file(const std::filesystem::path& path, const nlohmann::json& settings) {
    const std::string file = path.string();
    auto tmp = path;
    static std::atomic<unsigned> counter{0};  // unique per process and call: threads may race too
    tmp += ".creating." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
    std::string data(detail::store_magic, sizeof(detail::store_magic));
    nlohmann::json h;
    h["type"] = "header";
    h["format"] = 1;
    h["settings"] = settings;
    h["created_unix_ms"] = std::chrono::duration_cast<std::chrono::milliseconds>(
                               std::chrono::system_clock::now().time_since_epoch())
                               .count();
    detail::append_frame(data, detail::dump_json(h));
    {
      detail::unique_fd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
      if (fd.get() < 0)
        throw error(tmp.string() + ": cannot create label store: " + detail::errno_text());
      detail::write_all(fd.get(), data.data(), data.size(), 0, tmp.string());
      detail::sync_fd(fd.get(), tmp.string());
    }
    int linked = ::link(tmp.c_str(), path.c_str());
    int link_errno = errno;
    if (linked != 0 && (link_errno == EPERM || link_errno == EOPNOTSUPP) &&
        !std::filesystem::exists(path)) {
      // a filesystem without hard links (FAT, some network mounts): rename, racy only there
      linked = ::rename(tmp.c_str(), path.c_str());
      link_errno = errno;
    }
    ::unlink(tmp.c_str());
    if (linked != 0 && link_errno != EEXIST)
      throw error(file + ": cannot create label store: " + std::string(std::strerror(link_errno)));
    detail::sync_parent_dir(path);
  }

  void writer_loop() {
    std::string buf;
    std::vector<pending> batch;
    std::unique_lock lk(m_);
    for (;;) {
      cv_.wait(lk, [&] { return closed_ || !queue_.empty(); });
      if (queue_.empty()) break;  // closed and drained
      batch.swap(queue_);
      std::exception_ptr err = failed_;
      lk.unlock();
      buf.clear();
      std::vector<std::uint64_t> offsets;
      offsets.reserve(batch.size());
      for (auto& p : batch) {
        offsets.push_back(end_ + buf.size());
        buf += p.frame;
      }
      if (!err) {
        try {
          detail::write_all(fd_.get(), buf.data(), buf.size(), end_, path_.string());
          if (durability_ == durability::sync) detail::sync_fd(fd_.get(), path_.string());
          end_ += buf.size();
        } catch (...) {
          // a failed write may leave a torn tail; refuse further appends, reopening truncates it
          err = std::current_exception();
        }
      }
      {
        // counts first, so `appended()` already includes a record when its append returns
        std::lock_guard g(m_);
        if (err)
          failed_ = err;
        else
          done_ok_ += batch.size();
      }
      for (std::size_t i = 0; i < batch.size(); ++i) {
        if (!batch[i].done) continue;
        try {
          batch[i].done(offsets[i], err);
        } catch (...) {
          // a completion must not throw; nothing sensible to do on the writer thread
        }
      }
      lk.lock();
      done_ += batch.size();  // `flush` returns only after the completions ran
      batch.clear();
      idle_cv_.notify_all();
    }
  }

  std::filesystem::path path_;
  durability durability_;
  detail::unique_fd fd_;
  store_contents contents_;
  std::uint64_t end_ = 0, truncated_ = 0;

  mutable std::mutex m_;
  std::condition_variable cv_, idle_cv_;
  std::vector<pending> queue_;
  std::uint64_t queued_ = 0, done_ = 0, done_ok_ = 0;
  bool closed_ = false;
  std::exception_ptr failed_;
  std::thread writer_;
};

}  // namespace io
PLARE_END_NAMESPACE

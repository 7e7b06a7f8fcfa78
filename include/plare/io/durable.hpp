// SPDX-License-Identifier: MIT
/// @file io/durable.hpp
/// @brief One commit protocol for every directory artifact plare writes (trajectory datasets,
///        preference datasets, checkpoints), checksummed file lists, and one writer per output.
///
/// The mechanism: **stage, then exchange.** A new version of artifact `DIR` is written whole
/// into a private sibling `.NAME.plare-stage-PID-K/` (every file created, written, `fsync`ed;
/// `manifest.json` last, listing each file with its size and CRC-32C and a `generation` one
/// above the current version's; then the staging directory itself `fsync`ed). Only then is it
/// switched in with one `renameat2(RENAME_EXCHANGE)` (both names swap atomically, so `DIR` is at
/// every instant the old complete version or the new complete one), the parent directory is
/// `fsync`ed, and only after that the old version, now under the staging name, is removed.
/// Where the file system cannot exchange (EINVAL/ENOSYS), the fallback is two renames: `DIR`
/// aside to a second staging name, the new version into `DIR`; a crash between them leaves no
/// `DIR`, which recovery repairs from the two complete siblings.
///
/// Recovery, on every open (read or write) that can take the lock: among `DIR` and its
/// `.NAME.plare-stage-*` siblings the complete version (manifest parses, every listed file has
/// its size and checksum) with the highest generation becomes `DIR`; every other sibling is
/// removed (incomplete ones, and old versions a kill left behind). What was done is returned as
/// one line for the program to print. Without the lock (a writer is at work) nothing is touched:
/// `DIR` is complete anyway.
///
/// One writer per output: an exclusive `flock` on the sibling `.NAME.plare-lock` (a small file
/// kept beside the artifact; the kernel drops the lock when its holder dies, so a killed run
/// never leaves a stale lock). Within one process the lock is shared (re-entrant), so a command
/// holding its output's lock can still commit into it.
///
/// Every step goes through `file_system`, an interface whose default is POSIX: tests record the
/// order of writes, fsyncs and renames through it and inject failures (a full disk) into it.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/*.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <dirent.h>
#include <fcntl.h>
#include <stdio.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/label/crc32c.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The operations of the commit protocol. Every failure throws `data_error` naming the path.
/// Override to observe or fail them; `posix_file_system` performs them.
class file_system {
 public:
  virtual ~file_system() = default;
  /// Creates `p` (it must not exist) for writing; returns a descriptor.
  virtual int create(const std::filesystem::path& p) = 0;
  virtual void write(int fd, const void* data, std::size_t n, const std::filesystem::path& p) = 0;
  /// fsync of a file's data and size.
  virtual void sync(int fd, const std::filesystem::path& p) = 0;
  virtual void close(int fd, const std::filesystem::path& p) = 0;
  virtual void make_dir(const std::filesystem::path& p) = 0;
  /// fsync of a directory: makes the creates and renames inside it durable.
  virtual void sync_dir(const std::filesystem::path& p) = 0;
  /// Swaps the names `a` and `b` atomically; false if the file system cannot.
  virtual bool exchange(const std::filesystem::path& a, const std::filesystem::path& b) = 0;
  virtual void rename(const std::filesystem::path& from, const std::filesystem::path& to) = 0;
  virtual void remove_all(const std::filesystem::path& p) = 0;
};

namespace detail {
inline std::string errno_string(int e) { return std::strerror(e); }
inline std::string hex8(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", v);
  return buf;
}
}  // namespace detail

/// A write into an artifact that failed (a full disk, a file-size limit, an I/O error).
/// `file()` names the file as the user will know it, inside the artifact they asked for (never
/// a staging name); `artifact()` is that artifact's directory, so the program can name the
/// option it came from.
class write_error : public data_error {
 public:
  /// `cause`: what the system said ("write failed: No space left on device"); `consequence`:
  /// what it means for the artifact ("DIR is unchanged ...").
  write_error(const std::filesystem::path& file, const std::string& cause,
              const std::string& consequence, std::filesystem::path artifact)
      : data_error(file.string(), "", consequence.empty() ? cause : cause + "; " + consequence),
        artifact_(std::move(artifact)),
        cause_(cause) {}
  const std::filesystem::path& artifact() const noexcept { return artifact_; }
  const std::string& cause() const noexcept { return cause_; }

 private:
  std::filesystem::path artifact_;
  std::string cause_;
};

/// The real thing.
class posix_file_system : public file_system {
 public:
  int create(const std::filesystem::path& p) override {
    const int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) fail(p, "cannot create", errno);
    return fd;
  }
  void write(int fd, const void* data, std::size_t n, const std::filesystem::path& p) override {
    const char* c = static_cast<const char*>(data);
    while (n > 0) {
      const ssize_t w = ::write(fd, c, n);
      if (w < 0) {
        if (errno == EINTR) continue;
        fail(p, "write failed", errno);
      }
      c += w;
      n -= static_cast<std::size_t>(w);
    }
  }
  void sync(int fd, const std::filesystem::path& p) override {
    while (::fsync(fd) != 0)
      if (errno != EINTR) fail(p, "fsync failed", errno);
  }
  void close(int fd, const std::filesystem::path& p) override {
    if (::close(fd) != 0 && errno != EINTR) fail(p, "close failed", errno);
  }
  void make_dir(const std::filesystem::path& p) override {
    if (::mkdir(p.c_str(), 0755) != 0) fail(p, "cannot create directory", errno);
  }
  void sync_dir(const std::filesystem::path& p) override {
    const int fd = ::open(p.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) fail(p, "cannot open directory", errno);
    const int r = ::fsync(fd);
    const int e = errno;
    ::close(fd);
    // EINVAL: the file system has no directory fsync (some network mounts); nothing to do there
    if (r != 0 && e != EINVAL) fail(p, "directory fsync failed", e);
  }
  bool exchange(const std::filesystem::path& a, const std::filesystem::path& b) override {
#if defined(RENAME_EXCHANGE)
    if (::renameat2(AT_FDCWD, a.c_str(), AT_FDCWD, b.c_str(), RENAME_EXCHANGE) == 0) return true;
    if (errno == EINVAL || errno == ENOSYS || errno == ENOTSUP) return false;
    fail(b, "cannot exchange with " + a.string(), errno);
#else
    (void)a;
    (void)b;
#endif
    return false;
  }
  void rename(const std::filesystem::path& from, const std::filesystem::path& to) override {
    if (::rename(from.c_str(), to.c_str()) != 0)
      fail(to, "cannot rename " + from.string() + " to it", errno);
  }
  void remove_all(const std::filesystem::path& p) override {
    std::error_code ec;
    std::filesystem::remove_all(p, ec);
    if (ec) throw data_error(p.string(), "", "cannot remove: " + ec.message());
  }

 private:
  [[noreturn]] static void fail(const std::filesystem::path& p, const std::string& what, int e) {
    throw data_error(p.string(), "", what + ": " + detail::errno_string(e));
  }
};

/// The process's default file-system layer.
inline file_system& default_file_system() {
  static posix_file_system fs;
  return fs;
}

/// A listed file: its size and CRC-32C.
struct file_entry {
  std::uint64_t size = 0;
  std::uint32_t crc32c = 0;
};

/// The CRC-32C and size of a file on disk. @throws data_error naming the file.
inline file_entry checksum_file(const std::filesystem::path& p) {
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    throw data_error(
        p.string(), "",
        errno == ENOENT ? "file is missing" : "cannot open: " + detail::errno_string(errno));
  std::vector<char> buf(1 << 20);
  file_entry e;
  for (;;) {
    const ssize_t r = ::read(fd, buf.data(), buf.size());
    if (r < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      throw data_error(p.string(), "", "read failed: " + detail::errno_string(err));
    }
    if (r == 0) break;
    e.crc32c = detail::crc32c_update(e.crc32c, buf.data(), static_cast<std::size_t>(r));
    e.size += static_cast<std::uint64_t>(r);
  }
  ::close(fd);
  return e;
}

/// The `files` object of a manifest: name -> {size, crc32c}. Empty optional for a manifest of
/// a format version that had no file list.
inline std::optional<std::map<std::string, file_entry>> manifest_files(const nlohmann::json& m,
                                                                       const std::string& file) {
  if (!m.contains("files")) return std::nullopt;
  std::map<std::string, file_entry> out;
  const auto& f = m["files"];
  if (!f.is_object()) throw data_error(file, "files", "is not an object");
  for (auto it = f.begin(); it != f.end(); ++it) {
    const auto& v = it.value();
    try {
      file_entry e;
      e.size = v.at("size").get<std::uint64_t>();
      e.crc32c =
          static_cast<std::uint32_t>(std::stoul(v.at("crc32c").get<std::string>(), nullptr, 16));
      out[it.key()] = e;
    } catch (const std::exception&) {
      throw data_error(file, "files." + it.key(),
                       "is not {\"size\": N, \"crc32c\": \"hex\"} (value " + v.dump() + ")");
    }
  }
  return out;
}

/// Compares `p` with its listed entry. @throws data_error naming the file (and `field`).
inline void verify_file(const std::filesystem::path& p, const std::string& field,
                        const file_entry& want) {
  const file_entry got = checksum_file(p);
  if (got.size != want.size)
    throw data_error(p.string(), field,
                     "has " + std::to_string(got.size) + " bytes, the manifest lists " +
                         std::to_string(want.size) + " (truncated or replaced?)");
  if (got.crc32c != want.crc32c)
    throw data_error(p.string(), field,
                     "checksum mismatch: CRC-32C " + detail::hex8(got.crc32c) +
                         ", the manifest lists " + detail::hex8(want.crc32c) +
                         " (the file was changed or damaged)");
}

/// Verifies every file the manifest of `dir` lists. @throws data_error naming the first bad one.
inline void verify_artifact(const std::filesystem::path& dir, const nlohmann::json& manifest) {
  const auto files = manifest_files(manifest, (dir / "manifest.json").string());
  if (!files) return;
  for (const auto& [name, e] : *files) verify_file(dir / name, "", e);
}

/// A short content fingerprint of an artifact: the CRC-32C of its file list (names, sizes and
/// checksums of every file), so two artifacts with the same bytes have the same digest whatever
/// their path or generation. Empty for a manifest without a file list.
inline std::string artifact_digest(const nlohmann::json& manifest) {
  if (!manifest.contains("files")) return {};
  return detail::hex8(detail::crc32c(manifest["files"].dump()));
}

/// The digest of a JSON value (configurations).
inline std::string json_digest(const nlohmann::json& j) {
  return detail::hex8(detail::crc32c(j.dump()));
}

namespace detail {

struct artifact_names {
  std::filesystem::path target, parent;
  std::string name;
};

inline artifact_names names_of(const std::filesystem::path& dir) {
  artifact_names n;
  n.target = dir.lexically_normal();
  if (!n.target.has_filename()) n.target = n.target.parent_path();  // "a/b/" -> "a/b"
  n.name = n.target.filename().string();
  if (n.name.empty() || n.name == "." || n.name == "..")
    throw usage_error("path", "'" + dir.string() +
                                  "' does not name a directory plare can replace (give it a name)");
  n.parent = n.target.parent_path();
  if (n.parent.empty()) n.parent = ".";
  return n;
}
inline std::string stage_prefix(const std::string& name) { return "." + name + ".plare-stage-"; }

/// One open lock file per path in this process (flock conflicts between two descriptors of one
/// process too, so a second acquisition in the same process shares the first).
struct lock_holder {
  int fd = -1;
  std::filesystem::path file;
  ~lock_holder() {
    if (fd < 0) return;
    // unlinked while still locked: a process that opened the same inode and locks it after us
    // sees that the path no longer names its inode and starts again (see `try_acquire`)
    ::unlink(file.c_str());
    ::close(fd);
  }
};
inline std::mutex& lock_mutex() {
  static std::mutex m;
  return m;
}
inline std::map<std::string, std::weak_ptr<lock_holder>>& lock_table() {
  static std::map<std::string, std::weak_ptr<lock_holder>> t;
  return t;
}

}  // namespace detail

/// The exclusive writer lock of an artifact (`.NAME.plare-lock` beside it). Held while alive.
class artifact_lock {
 public:
  artifact_lock() = default;
  /// Takes the lock, or returns an empty lock if another process holds it (`held()` false) when
  /// `wait` is false. The parent directory is created if missing.
  static artifact_lock try_acquire(const std::filesystem::path& dir) {
    const auto n = detail::names_of(dir);
    std::error_code ec;
    std::filesystem::create_directories(n.parent, ec);
    const auto file = n.parent / ("." + n.name + ".plare-lock");
    std::lock_guard g(detail::lock_mutex());
    auto& slot = detail::lock_table()[std::filesystem::absolute(file).lexically_normal().string()];
    artifact_lock l;
    if (auto h = slot.lock()) {
      l.holder_ = h;
      return l;
    }
    auto h = std::make_shared<detail::lock_holder>();
    for (int attempt = 0;; ++attempt) {
      const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
      if (fd < 0)
        throw data_error(file.string(), "",
                         "cannot create the lock file: " + detail::errno_string(errno));
      if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
        const int e = errno;
        ::close(fd);
        if (e == EWOULDBLOCK) return l;
        throw data_error(file.string(), "", "cannot lock: " + detail::errno_string(e));
      }
      struct stat a {
      }, b{};
      if (::fstat(fd, &a) == 0 && ::stat(file.c_str(), &b) == 0 && a.st_ino == b.st_ino &&
          a.st_dev == b.st_dev) {
        h->fd = fd;
        break;
      }
      ::close(fd);  // the previous holder removed that file while we opened it: take the new one
      if (attempt > 100)
        throw data_error(file.string(), "", "cannot lock: the lock file keeps changing");
    }
    h->file = file;
    // informational: who holds it
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(h->fd, 0) == 0) (void)!::pwrite(h->fd, pid.data(), pid.size(), 0);
    slot = h;
    l.holder_ = h;
    return l;
  }
  /// Takes the lock. @throws error naming the output if another process writes it.
  static artifact_lock acquire(const std::filesystem::path& dir,
                               const std::string& option = "--out") {
    auto l = try_acquire(dir);
    if (!l.held()) {
      const auto n = detail::names_of(dir);
      std::string pid;
      std::ifstream(n.parent / ("." + n.name + ".plare-lock")) >> pid;
      throw usage_error(option, dir.string() + " is being written by another process" +
                                    (pid.empty() ? std::string() : " (pid " + pid + ")") +
                                    "; wait for it to finish or choose another output");
    }
    return l;
  }
  bool held() const noexcept { return holder_ != nullptr; }

 private:
  std::shared_ptr<detail::lock_holder> holder_;
};

namespace detail {

/// The generation of a complete version in `dir`, or nullopt if it is not complete.
inline std::optional<std::int64_t> complete_generation(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
  try {
    std::ifstream in(dir / "manifest.json");
    if (!in) return std::nullopt;
    const auto m = nlohmann::json::parse(in);
    if (!m.contains("files")) return std::nullopt;  // only protocol-written versions compete
    verify_artifact(dir, m);
    return m.value("generation", std::int64_t{0});
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

inline std::int64_t current_generation(const std::filesystem::path& dir) {
  try {
    std::ifstream in(dir / "manifest.json");
    if (!in) return 0;
    return nlohmann::json::parse(in).value("generation", std::int64_t{0});
  } catch (const std::exception&) {
    return 0;
  }
}

inline std::vector<std::filesystem::path> stage_siblings(const artifact_names& n) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  const std::string prefix = stage_prefix(n.name);
  for (std::filesystem::directory_iterator it(n.parent, ec), end; !ec && it != end;
       it.increment(ec))
    if (it->path().filename().string().rfind(prefix, 0) == 0) out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

/// Recovery proper; the caller holds the lock.
inline std::string recover_locked(const artifact_names& n, file_system& fs) {
  const auto stages = stage_siblings(n);
  if (stages.empty()) return {};
  std::error_code ec;
  const bool have_target = std::filesystem::exists(n.target, ec);
  const auto target_gen = have_target ? complete_generation(n.target) : std::nullopt;
  std::optional<std::filesystem::path> best;
  std::int64_t best_gen = target_gen ? *target_gen : -1;
  for (const auto& s : stages) {
    const auto g = complete_generation(s);
    if (g && *g > best_gen) {
      best = s;
      best_gen = *g;
    }
  }
  // the fallback's two renames interrupted in a directory without a manifest (a run folder):
  // the version moved aside (".old") is whole, put it back
  if (!best && !have_target)
    for (const auto& s : stages)
      if (s.extension() == ".old" && std::filesystem::is_directory(s, ec)) {
        fs.rename(s, n.target);
        fs.sync_dir(n.parent);
        return "recovered " + n.target.string() +
               ": put back the version an interrupted replacement had moved aside" +
               (recover_locked(n, fs).empty() ? std::string() : ", removed the rest");
      }
  std::string said;
  if (best) {
    if (have_target) {
      if (!fs.exchange(*best, n.target)) {
        auto aside = *best;
        aside += ".old";
        fs.rename(n.target, aside);
        fs.rename(*best, n.target);
      }
    } else {
      fs.rename(*best, n.target);
    }
    fs.sync_dir(n.parent);
    said = "recovered " + n.target.string() + ": took the complete version " +
           std::to_string(best_gen) + " an interrupted write had left";
  }
  std::size_t removed = 0;
  for (const auto& s : stage_siblings(n)) {
    fs.remove_all(s);
    ++removed;
  }
  fs.sync_dir(n.parent);
  if (said.empty())
    said = "recovered " + n.target.string() + ": removed " + std::to_string(removed) +
           " incomplete or superseded version(s) an interrupted write had left";
  else if (removed > 0)
    said += ", removed " + std::to_string(removed) + " other";
  return said;
}

/// Where `open_artifact` reports what it recovered; the program sets it to print the line.
inline std::function<void(const std::string&)>& recovery_reporter() {
  static std::function<void(const std::string&)> f;
  return f;
}

}  // namespace detail

/// Sets the function that hears the one-line account of each recovery (default: nobody).
inline void on_recovery(std::function<void(const std::string&)> f) {
  detail::recovery_reporter() = std::move(f);
}

/// Repairs whatever an interrupted write left around `dir` (see the file comment) if no other
/// process is writing it. Returns the one-line account, empty when there was nothing to do.
inline std::string recover_artifact(const std::filesystem::path& dir,
                                    file_system& fs = default_file_system()) {
  const auto n = detail::names_of(dir);
  std::error_code ec;
  if (!std::filesystem::is_directory(n.parent, ec)) return {};
  if (detail::stage_siblings(n).empty()) return {};
  auto lock = artifact_lock::try_acquire(dir);
  if (!lock.held()) return {};
  const std::string said = detail::recover_locked(n, fs);
  if (!said.empty() && detail::recovery_reporter()) detail::recovery_reporter()(said);
  return said;
}

/// Switches the directory `stage` (written whole, every file fsynced, a sibling of `dir`) in as
/// `dir`, replacing whatever `dir` was: `stage` fsynced, then one `renameat2(RENAME_EXCHANGE)`
/// (or the two-rename fallback, see the file comment), the parent fsynced, and only then the old
/// version removed and the parent fsynced again. The caller holds `dir`'s lock.
inline void commit_directory(const std::filesystem::path& stage, const std::filesystem::path& dir,
                             file_system& fs = default_file_system()) {
  const auto n = detail::names_of(dir);
  fs.sync_dir(stage);
  std::error_code ec;
  if (std::filesystem::exists(n.target, ec) || std::filesystem::is_symlink(n.target, ec)) {
    auto old = stage;
    if (fs.exchange(stage, n.target)) {
      fs.sync_dir(n.parent);  // the switch is durable before the old version goes
    } else {
      old += ".old";
      fs.rename(n.target, old);
      fs.rename(stage, n.target);
      fs.sync_dir(n.parent);
    }
    fs.remove_all(old);  // the old version
    fs.sync_dir(n.parent);
  } else {
    fs.rename(stage, n.target);
    fs.sync_dir(n.parent);
  }
}

/// Writes a new version of the artifact `dir` and commits it (see the file comment). Files are
/// added with `add`; `commit` writes the manifest with the file list and generation and switches
/// the version in. Destroyed without `commit` (an exception, a full disk): the staging directory
/// is removed and `dir` is untouched.
class artifact_writer {
 public:
  explicit artifact_writer(const std::filesystem::path& dir,
                           file_system& fs = default_file_system())
      : names_(detail::names_of(dir)), fs_(&fs), lock_(artifact_lock::acquire(dir)) {
    std::filesystem::create_directories(names_.parent);
    const std::string said = detail::recover_locked(names_, *fs_);
    if (!said.empty() && detail::recovery_reporter()) detail::recovery_reporter()(said);
    static std::atomic<unsigned> counter{0};
    stage_ = names_.parent / (detail::stage_prefix(names_.name) + std::to_string(::getpid()) + "-" +
                              std::to_string(counter.fetch_add(1)));
    generation_ = detail::current_generation(names_.target) + 1;
    fs_->make_dir(stage_);
    staged_ = true;
  }
  artifact_writer(const artifact_writer&) = delete;
  artifact_writer& operator=(const artifact_writer&) = delete;
  ~artifact_writer() {
    if (!staged_) return;
    try {
      fs_->remove_all(stage_);
    } catch (...) {
      // best effort: recovery removes it on the next open
    }
  }

  const std::filesystem::path& target() const noexcept { return names_.target; }
  const std::filesystem::path& staging_dir() const noexcept { return stage_; }
  std::int64_t generation() const noexcept { return generation_; }

  /// Writes file `name` from the concatenation of `parts`, fsyncs it and lists it.
  /// A failure is a `write_error` naming `dir/name` (not the staging file) and saying that `dir`
  /// is unchanged; the staging directory is removed when the writer is destroyed.
  void add(const std::string& name, std::initializer_list<std::string_view> parts) {
    const auto p = stage_ / name;
    try {
      const int fd = fs_->create(p);
      file_entry e;
      try {
        for (auto part : parts) {
          fs_->write(fd, part.data(), part.size(), p);
          e.crc32c = detail::crc32c_update(e.crc32c, part.data(), part.size());
          e.size += part.size();
        }
        fs_->sync(fd, p);
      } catch (...) {
        try {
          fs_->close(fd, p);
        } catch (...) {
        }
        throw;
      }
      fs_->close(fd, p);
      if (name != "manifest.json") files_[name] = e;
    } catch (const data_error& err) {
      throw unchanged(names_.target / name, err);
    }
  }
  void add(const std::string& name, std::string_view data) { add(name, {data}); }

  /// Adds "files" and "generation" to `manifest`, writes it, and switches the new version in.
  void commit(nlohmann::json manifest) {
    nlohmann::json files = nlohmann::json::object();
    for (const auto& [name, e] : files_)
      files[name] = {{"size", e.size}, {"crc32c", detail::hex8(e.crc32c)}};
    manifest["files"] = files;
    manifest["generation"] = generation_;
    add("manifest.json", manifest.dump(2) + "\n");
    // a failure from here on leaves under the staging name the new version (before the switch),
    // the old one (after it) or nothing; the destructor removes it either way
    commit_directory(stage_, names_.target, *fs_);
    staged_ = false;
    manifest_ = std::move(manifest);
  }

  /// The manifest as committed.
  const nlohmann::json& manifest() const noexcept { return manifest_; }

 private:
  write_error unchanged(const std::filesystem::path& file, const data_error& err) const {
    return write_error(
        file, err.reason(),
        names_.target.string() + " is unchanged (the new version, staged beside it, is removed)",
        names_.target);
  }

  detail::artifact_names names_;
  file_system* fs_;
  artifact_lock lock_;
  std::filesystem::path stage_;
  std::int64_t generation_ = 1;
  bool staged_ = false;
  std::map<std::string, file_entry> files_;
  nlohmann::json manifest_;
};

/// Replaces the single file `file` with `data` atomically and durably: a sibling temporary file
/// written and fsynced, renamed over `file`, the directory fsynced. No temporary file is left on
/// failure.
/// The temporary files a killed `write_file_atomic` of a file in `dir` left (`NAME.plare-tmp-PID`).
inline std::vector<std::filesystem::path> stale_temporaries(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().filename().string().find(".plare-tmp-") != std::string::npos)
      out.push_back(it->path());
  return out;
}

/// Removes what `stale_temporaries` finds; the caller holds the lock of the artifact `dir` is
/// (or is in). Returns how many it removed.
inline std::size_t remove_stale_temporaries(const std::filesystem::path& dir) {
  std::size_t n = 0;
  std::error_code ec;
  for (const auto& p : stale_temporaries(dir)) n += std::filesystem::remove(p, ec) ? 1 : 0;
  return n;
}

/// Replaces the single file `file` with `data` atomically and durably: a sibling temporary file
/// written and fsynced, renamed over `file`, the directory fsynced. No temporary file is left on
/// failure, and one a killed earlier write left (`file.plare-tmp-*`) is removed first; the
/// caller holds the lock of the artifact `file` belongs to. A failure is a `write_error` naming
/// `file` (never the temporary) and saying that `file` is unchanged.
inline void write_file_atomic(const std::filesystem::path& file, const std::string& data,
                              file_system& fs = default_file_system()) {
  const auto dir = file.parent_path().empty() ? std::filesystem::path(".") : file.parent_path();
  const std::string prefix = file.filename().string() + ".plare-tmp-";
  std::error_code ec;
  for (const auto& p : stale_temporaries(dir))
    if (p.filename().string().rfind(prefix, 0) == 0) std::filesystem::remove(p, ec);
  auto tmp = file;
  tmp += ".plare-tmp-" + std::to_string(::getpid());
  try {
    const int fd = fs.create(tmp);
    try {
      fs.write(fd, data.data(), data.size(), tmp);
      fs.sync(fd, tmp);
    } catch (...) {
      try {
        fs.close(fd, tmp);
      } catch (...) {
      }
      throw;
    }
    fs.close(fd, tmp);
    fs.rename(tmp, file);
  } catch (const data_error& err) {
    std::filesystem::remove(tmp, ec);
    throw write_error(file, err.reason(), file.string() + " is unchanged", dir);
  }
  fs.sync_dir(dir);
}

/// Appends `line` + '\n' to a log file and fsyncs it. Logs are only ever appended; a resumed
/// run cuts a log back to a byte offset (`truncate_log`), never rewrites it from the start.
inline void append_log_line(const std::filesystem::path& file, const std::string& line) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0)
    throw data_error(file.string(), "",
                     "cannot open for appending: " + detail::errno_string(errno));
  const std::string data = line + "\n";
  posix_file_system p;
  try {
    p.write(fd, data.data(), data.size(), file);
    p.sync(fd, file);
  } catch (const data_error& err) {
    ::close(fd);
    throw write_error(file, err.reason(), "",
                      file.parent_path().empty() ? std::filesystem::path(".") : file.parent_path());
  }
  ::close(fd);
}

/// Cuts `file` back to its first `bytes` bytes (durably). A no-op if it is already that short.
inline void truncate_log(const std::filesystem::path& file, std::uint64_t bytes) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec) || std::filesystem::file_size(file, ec) <= bytes) return;
  const int fd = ::open(file.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw data_error(file.string(), "", "cannot open: " + detail::errno_string(errno));
  const int r = ::ftruncate(fd, static_cast<off_t>(bytes));
  const int e = errno;
  if (r == 0) ::fsync(fd);
  ::close(fd);
  if (r != 0) throw data_error(file.string(), "", "cannot truncate: " + detail::errno_string(e));
}

/// The first non-finite element of a (rows, cols) C-order array, as a data_error naming the
/// file, the field, the row and the column; nothing if all are finite.
template <class T>
void require_finite(const std::vector<T>& v, std::int64_t cols, const std::string& file,
                    const std::string& field) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) [[unlikely]] {
      const auto c = cols > 0 ? cols : 1;
      const auto row = static_cast<std::int64_t>(i) / c, col = static_cast<std::int64_t>(i) % c;
      throw data_error(file, field,
                       "non-finite value " + std::to_string(v[i]) + " at row " +
                           std::to_string(row) +
                           (cols > 0 ? ", column " + std::to_string(col) : std::string()) +
                           " (plare trains only on finite numbers)");
    }
  }
}

}  // namespace io
PLARE_END_NAMESPACE

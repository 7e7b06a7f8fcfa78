// SPDX-License-Identifier: MIT
// The program's output and input rules, one place for every subcommand (issue 15):
// - an output is a new path, or an artifact of the same kind that the command resumes; anything
//   else is refused with the reason, and `--force` replaces it (atomically for artifacts);
// - one writer per output (`plare::io::artifact_lock`), held for the whole command;
// - paths are checked writable and encodable, and sizes against free memory, before any paid
//   work starts;
// - artifacts are bound to their inputs: a consumer compares the recorded digests and names
//   what differs.
#pragma once

#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <plare/core/error.hpp>
#include <plare/io/durable.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace plare_cli {

/// What is at a path, as far as the output rules care.
inline std::string artifact_kind(const std::filesystem::path& p) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(p, ec)) return "";
  if (!fs::is_directory(p, ec)) return "a file";
  auto format_of = [](const fs::path& manifest) -> std::string {
    try {
      std::ifstream in(manifest);
      if (!in) return "";
      return nlohmann::json::parse(in).value("format", "");
    } catch (const std::exception&) {
      return "";
    }
  };
  const std::string f = format_of(p / "manifest.json");
  if (!f.empty()) return f;
  if (format_of(p / "run.json") == "plare.run" ||
      format_of(p / "checkpoint" / "manifest.json") == "plare.checkpoint")
    return "plare.run";
  if (fs::is_empty(p, ec)) return "empty";
  return "a directory that is not a plare artifact";
}

inline std::string describe_kind(const std::string& k) {
  if (k == "plare.trajectories") return "a trajectory dataset";
  if (k == "plare.preferences") return "a preference dataset";
  if (k == "plare.checkpoint") return "a checkpoint";
  if (k == "plare.run") return "a training run folder";
  return k;
}

/// True if `s` is valid UTF-8 (paths are recorded in JSON manifests and summaries).
inline bool valid_utf8(const std::string& s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    const int n = c < 0x80 ? 0 : (c >> 5) == 6 ? 1 : (c >> 4) == 14 ? 2 : (c >> 3) == 30 ? 3 : -1;
    if (n < 0 || i + static_cast<std::size_t>(n) >= s.size()) return false;
    for (int k = 1; k <= n; ++k)
      if ((static_cast<unsigned char>(s[i + static_cast<std::size_t>(k)]) >> 6) != 2) return false;
    i += static_cast<std::size_t>(n) + 1;
  }
  return true;
}

/// A path the command will write: encodable, and its nearest existing ancestor writable.
inline void require_writable_path(const std::string& path, const char* option) {
  namespace fs = std::filesystem;
  if (path.empty()) throw plare::usage_error(option, "is empty");
  if (!valid_utf8(path))
    throw plare::usage_error(option,
                             "'" + path +
                                 "' is not valid UTF-8; plare records paths in JSON manifests, "
                                 "so choose a path that is");
  fs::path p = fs::absolute(fs::path(path)).lexically_normal();
  if (!p.has_filename()) p = p.parent_path();
  fs::path dir = p.parent_path();
  std::error_code ec;
  while (!dir.empty() && !fs::exists(dir, ec) && dir != dir.root_path()) dir = dir.parent_path();
  if (!fs::is_directory(dir, ec))
    throw plare::usage_error(option, "'" + path + "': " + dir.string() + " is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw plare::usage_error(option, "'" + path + "': cannot create files in " + dir.string() +
                                         " (" + std::strerror(errno) + ")");
}

/// A staging directory removed when its owner goes (before the lock, declared earlier, is
/// released): a forced run that fails leaves nothing beside the old run folder.
struct staging_cleanup {
  std::filesystem::path path;
  staging_cleanup() = default;
  staging_cleanup(const staging_cleanup&) = delete;
  staging_cleanup& operator=(const staging_cleanup&) = delete;
  staging_cleanup(staging_cleanup&& o) noexcept : path(std::exchange(o.path, {})) {}
  staging_cleanup& operator=(staging_cleanup&& o) noexcept {
    std::swap(path, o.path);
    return *this;
  }
  ~staging_cleanup() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);  // after a commit: nothing there
  }
};

/// An output claimed by a command: the rules checked and the writer lock held until destroyed.
struct claimed_output {
  plare::io::artifact_lock lock;
  std::string found;  ///< the kind found there before ("" for a new path)
  bool resumed = false;
  /// A run folder replaced with --force: the new run is written here (a staging sibling of the
  /// path) and switched in by `commit_staged`; empty otherwise.
  std::filesystem::path staged;
  staging_cleanup cleanup;  ///< removes `staged` unless it was committed
};

/// The outputs this process claimed: `output_error_message` names the option a failed write
/// came from, and the path the user gave instead of a staging directory.
struct claimed_record {
  std::filesystem::path path, staged;
  std::string option;
};
inline std::vector<claimed_record>& claimed_outputs() {
  static std::vector<claimed_record> v;
  return v;
}

/// `file` with a leading `from` replaced by `to`; nullopt if `file` is not under `from`.
inline std::optional<std::filesystem::path> rebase(const std::filesystem::path& file,
                                                   const std::filesystem::path& from,
                                                   const std::filesystem::path& to) {
  namespace fs = std::filesystem;
  if (from.empty()) return std::nullopt;
  const auto f = fs::absolute(file).lexically_normal(), b = fs::absolute(from).lexically_normal();
  const auto rel = f.lexically_relative(b);
  if (rel.empty() || *rel.begin() == "..") return std::nullopt;
  return rel == "." ? to : to / rel;
}

/// A failed write (`plare::io::write_error`) restated for the user: the file inside the output
/// they asked for (not a staging name), and the option that named it.
/// Returns the error and the option ("" when the file is in no claimed output).
inline std::pair<plare::data_error, std::string> output_error(const plare::io::write_error& e) {
  for (const auto& c : claimed_outputs()) {
    const std::string head = "cannot write " + c.option + " " + c.path.string() + ": ";
    // inside a forced run's staging directory: the old run is what the user cares about
    if (const auto file = rebase(e.file(), c.staged, c.path))
      return {plare::data_error(file->string(), e.field(),
                                head + e.cause() + "; " + c.path.string() +
                                    " is unchanged (the new run, written beside it, is removed)"),
              c.option};
    if (const auto file = rebase(e.file(), c.path, c.path))
      return {plare::data_error(file->string(), e.field(), head + e.reason()), c.option};
  }
  return {plare::data_error(e.file(), e.field(), e.reason()), ""};
}

/// Switches the run folder a forced command wrote in `c.staged` in as `path`, replacing the old
/// one atomically (`plare::io::commit_directory`); a no-op for an output that was not staged.
inline void commit_staged(claimed_output& c, const std::string& path) {
  if (c.staged.empty()) return;
  plare::io::commit_directory(c.staged, path);
  for (auto& r : claimed_outputs())
    if (r.staged == c.staged) r.staged.clear();
  c.staged.clear();
}

/// Applies the output rules to `path` for an artifact of kind `kind` (a format name). With
/// `resumable`, an existing artifact of that kind is the command's to continue; otherwise it is
/// refused unless `force`. `force` on a directory artifact leaves the replacement to the commit
/// (atomic); a run folder is moved aside and removed now.
inline claimed_output claim_output(const std::string& path, const std::string& kind, bool resumable,
                                   bool force, const char* option = "--out") {
  namespace fs = std::filesystem;
  require_writable_path(path, option);
  claimed_output c;
  c.lock = plare::io::artifact_lock::acquire(path, option);
  plare::io::recover_artifact(path);
  claimed_outputs().push_back({fs::path(path), {}, option});
  c.found = artifact_kind(path);
  // temporary files a kill left inside the output (a run folder's run.json.plare-tmp-PID) go
  // now, under the lock; a directory that held nothing else (killed while writing its first
  // run.json) is then an empty one, free for the command
  if (c.found == "plare.run") plare::io::remove_stale_temporaries(path);
  if (c.found == "a directory that is not a plare artifact") {
    std::error_code ec;
    bool only_temporaries = true;
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec))
      only_temporaries = only_temporaries &&
                         it->path().filename().string().find(".plare-tmp-") != std::string::npos;
    if (only_temporaries && plare::io::remove_stale_temporaries(path) > 0)
      c.found = artifact_kind(path);
  }
  if (c.found.empty() || c.found == "empty") return c;
  if (c.found == kind && resumable && !force) {
    c.resumed = true;
    return c;
  }
  if (!force)
    throw plare::usage_error(option,
                             path + " exists and is " + describe_kind(c.found) +
                                 (c.found == kind ? " (this command does not resume one)" : "") +
                                 "; choose a new path, or pass --force to replace it");
  if (kind == "plare.run") {
    // a run folder is written over the whole command, so no single commit makes it: the new
    // run is written into a staging sibling and switched in by `commit_staged` (one
    // RENAME_EXCHANGE); until then the old one stays whole, and a kill leaves a staging
    // directory that the next open removes (io::recover_artifact)
    const auto p = fs::path(path).lexically_normal();
    const auto name = (p.has_filename() ? p : p.parent_path()).filename();
    auto parent = (p.has_filename() ? p : p.parent_path()).parent_path();
    if (parent.empty()) parent = ".";
    c.staged =
        parent / ("." + name.string() + ".plare-stage-" + std::to_string(::getpid()) + "-forced");
    plare::io::default_file_system().make_dir(c.staged);
    c.cleanup.path = c.staged;
    claimed_outputs().back().staged = c.staged;
  }
  // any other kind is replaced by the artifact's own commit, atomically (files included)
  return c;
}

/// Free memory in bytes (MemAvailable), 0 if unknown.
inline std::uint64_t available_memory() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return 0;
}

/// Refuses work whose arrays would need more than the free memory, naming the option.
inline void require_memory(double bytes, const char* option, const std::string& what) {
  const auto avail = available_memory();
  if (avail > 0 && bytes > static_cast<double>(avail))
    throw plare::usage_error(
        option, what + " needs about " + std::to_string(static_cast<long long>(bytes / (1 << 20))) +
                    " MiB, more than the " + std::to_string(avail >> 20) + " MiB of free memory");
}

/// Compares a digest an artifact recorded with the one its input has now.
inline void require_same_input(const nlohmann::json& recorded, const std::string& now,
                               const std::string& file, const std::string& field,
                               const std::string& what) {
  if (!recorded.is_string() || recorded.get<std::string>().empty() || now.empty())
    return;  // version 1: nothing recorded
  if (recorded.get<std::string>() != now)
    throw plare::data_error(
        file, field,
        what + ": digest " + recorded.get<std::string>() + " recorded, " + now + " now");
}

}  // namespace plare_cli

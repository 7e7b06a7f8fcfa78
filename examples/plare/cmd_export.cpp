// SPDX-License-Identifier: MIT
// `plare export` and `plare import`: datasets in the field's formats. Out: CPL / PLARE segment
// files (.npz, what their Python loaders read unchanged) and Minari datasets; in: Minari and D4RL
// HDF5 into a plare dataset directory. (CPL .npz files are read directly by info, label, train.)
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <plare/io/dataset_io.hpp>

#ifdef PLARE_HAS_NPZ
#include <plare/npz/cpl_npz.hpp>
#endif
#ifdef PLARE_HAS_HDF5
#include <plare/hdf5/minari.hpp>
#endif

#include "cli.hpp"
#include "datasets.hpp"
#include "guards.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::export_cmd {
namespace fs = std::filesystem;

struct export_options {
  std::string format, dataset, labels, out, dataset_id;
  bool force = false;
};

/// A single output file (or a Minari folder): new, or replaced with --force; one writer at a time.
[[maybe_unused]] plare::io::artifact_lock claim_file(const std::string& out, bool force) {
  plare_cli::require_writable_path(out, "--out");
  auto lock = plare::io::artifact_lock::acquire(out, "--out");
  std::error_code ec;
  if (fs::exists(out, ec) && !force)
    throw plare::usage_error("--out",
                             out + " exists; choose a new path, or pass --force to replace it");
  return lock;
}

plare_cli::summary run_export(const export_options& o) {
  if (o.format == "cpl-npz") {
#ifdef PLARE_HAS_NPZ
    if (o.labels.empty())
      throw plare::usage_error(
          "--labels", "is required for cpl-npz: the file stores the labelled pairs' segments");
    const auto lock = claim_file(o.out, o.force);
    const auto input = plare_cli::load_dataset_input<double>(o.dataset);
    plare::io::artifact_info labels_info;
    const auto prefs = plare::io::load_preferences(o.labels, &labels_info);
    plare_cli::require_same_input(
        labels_info.manifest.value("/inputs/dataset/digest"_json_pointer, nlohmann::json()),
        input.info.digest, (fs::path(o.labels) / "manifest.json").string(), "inputs.dataset.digest",
        "the labels were made from another dataset than --dataset " + o.dataset);
    plare::npz::write_cpl_npz(o.out, input.ds, prefs, o.labels);
    const auto c = prefs.counts();
    const auto bytes = fs::file_size(o.out);
    plare_cli::say("wrote " + o.out + ": " + std::to_string(2 * prefs.size()) + " segments of " +
                   std::to_string(prefs.records.front().pair.first.length) +
                   " steps, vlm_label for " + std::to_string(prefs.size()) +
                   " pairs (segment i against i + " + std::to_string(prefs.size()) + "; first " +
                   std::to_string(c.first) + ", second " + std::to_string(c.second) + ", equal " +
                   std::to_string(c.equal) + "), " + std::to_string(bytes) + " bytes");
    return {{"command", "export"},          {"format", o.format},    {"out", o.out},
            {"segments", 2 * prefs.size()}, {"pairs", prefs.size()}, {"bytes", bytes}};
#else
    throw plare::usage_error("--format", "cpl-npz needs a build with plare::npz (libzip-dev)");
#endif
  }
#ifdef PLARE_HAS_HDF5
  if (!o.labels.empty())
    throw plare::usage_error("--labels", "a Minari dataset holds episodes, not labels");
  const auto lock = claim_file(o.out, o.force);
  const auto input = plare_cli::load_dataset_input<double>(o.dataset);
  const std::string id =
      o.dataset_id.empty() ? plare::hdf5::default_minari_id(input.ds) : o.dataset_id;
  plare::hdf5::write_minari(o.out, input.ds, id);
  plare_cli::say("wrote Minari dataset " + id + " to " + o.out + ": " +
                 std::to_string(input.ds.episode_count()) + " episodes, " +
                 std::to_string(input.ds.step_count()) + " steps");
  return {{"command", "export"},
          {"format", o.format},
          {"out", o.out},
          {"dataset_id", id},
          {"episodes", input.ds.episode_count()},
          {"steps", input.ds.step_count()}};
#else
  throw plare::usage_error("--format", "minari needs a build with plare::hdf5 (libhdf5-dev)");
#endif
}

struct import_options {
  std::string format, input, out, task;
  bool force = false;
};

#ifdef PLARE_HAS_HDF5
/// The child's side of run_import: reads the HDF5 file and writes the plare dataset. Its
/// failure, as one JSON object on `fd` ({kind, file, field, option, reason, message}).
void import_in_child(const import_options& o, int fd) noexcept {
  nlohmann::json failure;
  try {
    auto ds = o.format == "minari" ? plare::hdf5::read_minari<float>(o.input)
                                   : plare::hdf5::read_d4rl<float>(o.input);
    if (!o.task.empty()) ds.task = o.task;
    plare::io::save_dataset(o.out, ds);
  } catch (const plare::data_error& e) {
    failure = {{"kind", "data"}, {"file", e.file()}, {"field", e.field()}, {"reason", e.reason()}};
  } catch (const plare::usage_error& e) {
    failure = {{"kind", "usage"}, {"option", e.option()}, {"reason", e.reason()}};
  } catch (const plare::error& e) {
    failure = {{"kind", "failure"}, {"message", std::string(e.message())}};
  } catch (const std::exception& e) {
    failure = {{"kind", "foreign"}, {"message", e.what()}};
  } catch (...) {
    failure = {{"kind", "foreign"}, {"message", "an unknown exception"}};
  }
  if (failure.is_null()) ::_exit(0);
  try {
    const std::string text = failure.dump();
    for (std::size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n <= 0) break;
      done += static_cast<std::size_t>(n);
    }
  } catch (...) {
  }
  ::_exit(1);
}

/// Runs the import in a child process. libhdf5 1.10.8 (Debian 12's) overflows a heap buffer
/// inside H5Dopen2 on some damaged files (tests/fuzz/README.md, finding 14), and libhdf5 cannot
/// be fixed from here: so the file is read where a crash or a corrupted heap cannot reach this
/// process. A crash (a signal) is the input file's data_error; any other failure is the child's
/// error, rethrown here as it was thrown. What the child wrote is then read back and verified.
void import_isolated(const import_options& o) {
  int fds[2];
  if (::pipe(fds) != 0)
    throw plare::error("plare import: cannot make a pipe: " + std::string(std::strerror(errno)));
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw plare::error("plare import: cannot start the reader process: " +
                       std::string(std::strerror(errno)));
  }
  if (pid == 0) {
    ::close(fds[0]);
    import_in_child(o, fds[1]);
  }
  ::close(fds[1]);
  std::string text;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n > 0) {
      text.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::strsignal(sig);
    throw plare::data_error(
        o.input, "",
        "reading it crashed libhdf5 (signal " + std::to_string(sig) + ", " + (name ? name : "?") +
            "): the file is likely damaged; nothing was imported (plare reads HDF5 in a separate "
            "process, so the crash stopped only that process)");
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  nlohmann::json f = nlohmann::json::parse(text, nullptr, false);
  const auto str = [&](const char* k) {
    return f.is_object() && f.contains(k) && f[k].is_string() ? f[k].get<std::string>()
                                                              : std::string();
  };
  const std::string kind = str("kind");
  if (kind == "data") throw plare::data_error(str("file"), str("field"), str("reason"));
  if (kind == "usage") throw plare::usage_error(str("option"), str("reason"));
  if (kind == "failure") throw plare::error(str("message"));
  throw plare::data_error(o.input, "",
                          "the reader process failed (exit status " +
                              std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")" +
                              (str("message").empty() ? "" : ": " + str("message")));
}
#endif

plare_cli::summary run_import(const import_options& o) {
#ifdef PLARE_HAS_HDF5
  const auto claimed = plare_cli::claim_output(o.out, "plare.trajectories", false, o.force);
  import_isolated(o);
  const auto ds = plare::io::load_dataset<float>(o.out);  // every checksum verified
  plare_cli::say("imported " + o.input + " (" + o.format + ") to " + o.out + ": " +
                 std::to_string(ds.episode_count()) + " episodes, " +
                 std::to_string(ds.step_count()) + " steps, observation " +
                 std::to_string(ds.observation_dim()) + ", action " +
                 std::to_string(ds.action_dim()));
  auto s = plare::io::describe_dataset(ds);
  s["command"] = "import";
  s["format"] = o.format;
  s["out"] = o.out;
  return s;
#else
  throw plare::usage_error("--format", o.format + " needs a build with plare::hdf5 (libhdf5-dev)");
#endif
}

plare_cli::registrar reg_export{
    {"export",
     "write a dataset (and its labels) in another tool's format: cpl-npz (CPL / PLARE) or minari",
     [](CLI::App& app) {
       auto o = std::make_shared<export_options>();
       app.add_option("--format", o->format, "cpl-npz or minari")
           ->required()
           ->check(CLI::IsMember({"cpl-npz", "minari"}));
       app.add_option("--dataset", o->dataset, "trajectory dataset directory")->required();
       app.add_option("--labels", o->labels, "preference dataset directory (cpl-npz: required)");
       app.add_option("--out", o->out,
                      "the .npz file (cpl-npz) or the Minari dataset folder (minari)")
           ->required();
       app.add_option("--dataset-id", o->dataset_id,
                      "minari: the dataset id (default: plare/<task>-v0)");
       app.add_flag("--force", o->force, "replace what is at --out");
       return [o] { return run_export(*o); };
     }}};

plare_cli::registrar reg_import{
    {"import", "read a Minari or D4RL HDF5 dataset into a plare dataset directory",
     [](CLI::App& app) {
       auto o = std::make_shared<import_options>();
       app.add_option("--format", o->format,
                      "minari (a dataset folder or its data/main_data.hdf5) or d4rl (one .hdf5)")
           ->required()
           ->check(CLI::IsMember({"minari", "d4rl"}));
       app.add_option("--input", o->input, "what to read")->required();
       app.add_option("--out", o->out, "the plare dataset directory to write")->required();
       app.add_option("--task", o->task,
                      "the task name recorded in the dataset (default: the source's)");
       app.add_flag("--force", o->force, "replace the dataset at --out");
       return [o] { return run_import(*o); };
     }}};
}  // namespace plare_cli::export_cmd

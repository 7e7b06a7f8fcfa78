// SPDX-License-Identifier: MIT
// The commit protocol of io/durable.hpp through a recording and failing file-system layer: the
// order of writes, fsyncs and renames; a full disk leaves the old artifact and no staging
// directory; recovery takes a complete staged version and drops an incomplete one; checksums
// and non-finite values are reported with the file; one writer per output.
#include <doctest/doctest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/io/durable.hpp>

#include "io_test_util.hpp"

namespace fs = std::filesystem;

namespace {

plare::trajectory_dataset<double> make_dataset(std::uint64_t seed, plare::index episodes = 4) {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::behaviour_options opt;
  opt.episodes = episodes;
  opt.mix = {{"expert", 0.5}, {"biased", 0.5}};
  plare::rng g(seed);
  return plare::generate_dataset(reg.find("point-mass"), env, opt, g);
}

/// Records every operation as "op name" (name relative to the artifact's parent: stage
/// directories become "STAGE"), and can fail the write that crosses `fail_after_bytes`.
struct recording_fs : plare::io::posix_file_system {
  std::vector<std::string> log;
  std::map<int, fs::path> open_files;
  std::uint64_t written = 0;
  std::uint64_t fail_after_bytes = ~std::uint64_t{0};
  bool can_exchange = true;

  fs::path base;  ///< names are logged relative to this (the artifact's parent)
  explicit recording_fs(fs::path b) : base(std::move(b)) {}

  std::string rel(const fs::path& p) const {
    std::string out;
    for (const auto& part : p.lexically_relative(base)) {
      std::string s = part.string();
      if (s.find(".plare-stage-") != std::string::npos)
        s = s.find(".old") != std::string::npos ? "STAGE.old" : "STAGE";
      if (!out.empty()) out += "/";
      out += s;
    }
    return out;
  }
  int create(const fs::path& p) override {
    const int fd = posix_file_system::create(p);
    open_files[fd] = p;
    log.push_back("create " + rel(p));
    return fd;
  }
  void write(int fd, const void* d, std::size_t n, const fs::path& p) override {
    if (written + n > fail_after_bytes) {
      const auto room = static_cast<std::size_t>(fail_after_bytes - written);
      posix_file_system::write(fd, d, room, p);
      written += room;
      log.push_back("write-failed " + rel(p));
      throw plare::data_error(p.string(), "", "write failed: No space left on device");
    }
    posix_file_system::write(fd, d, n, p);
    written += n;
    if (log.empty() || log.back() != "write " + rel(p)) log.push_back("write " + rel(p));
  }
  void sync(int fd, const fs::path& p) override {
    log.push_back("fsync " + rel(p));
    posix_file_system::sync(fd, p);
  }
  void close(int fd, const fs::path& p) override {
    log.push_back("close " + rel(p));
    open_files.erase(fd);
    posix_file_system::close(fd, p);
  }
  void make_dir(const fs::path& p) override {
    log.push_back("mkdir " + rel(p));
    posix_file_system::make_dir(p);
  }
  void sync_dir(const fs::path& p) override {
    log.push_back("fsync-dir " + rel(p));
    posix_file_system::sync_dir(p);
  }
  bool exchange(const fs::path& a, const fs::path& b) override {
    if (!can_exchange) return false;
    log.push_back("exchange " + rel(a) + " " + rel(b));
    return posix_file_system::exchange(a, b);
  }
  void rename(const fs::path& a, const fs::path& b) override {
    log.push_back("rename " + rel(a) + " " + rel(b));
    posix_file_system::rename(a, b);
  }
  void remove_all(const fs::path& p) override {
    log.push_back("remove " + rel(p));
    posix_file_system::remove_all(p);
  }
  std::ptrdiff_t at(const std::string& entry) const {
    const auto it = std::find(log.begin(), log.end(), entry);
    return it == log.end() ? -1 : it - log.begin();
  }
};

std::vector<std::string> siblings(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir.parent_path()))
    if (e.path() != dir) out.push_back(e.path().filename().string());
  return out;
}

std::string load_error(const fs::path& dir) {
  try {
    (void)plare::io::load_dataset<double>(dir);
  } catch (const plare::data_error& e) {
    return e.what();
  }
  return "no error";
}

void flip_byte(const fs::path& p, std::uint64_t offset) {
  std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(static_cast<std::streamoff>(offset));
  char c = 0;
  f.read(&c, 1);
  c = static_cast<char>(c ^ 0x10);
  f.seekp(static_cast<std::streamoff>(offset));
  f.write(&c, 1);
}

}  // namespace

TEST_CASE(
    "commit order: every file fsynced before the switch, the switch durable before the old version "
    "goes") {
  plare_test::temp_dir d("order");
  const auto art = d.path / "art";
  plare::io::save_dataset(art, make_dataset(1));  // an old version to replace
  recording_fs rec(d.path);
  plare::io::save_dataset(art, make_dataset(2), rec);
  const auto& log = rec.log;
  INFO("log:\n"
       << [&] {
            std::string s;
            for (auto& l : log) s += l + "\n";
            return s;
          }());
  const auto exchange = rec.at("exchange STAGE art");
  REQUIRE(exchange >= 0);
  // every created file: write, fsync, close, all before the exchange; manifest.json last
  std::ptrdiff_t last_create = -1;
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log[i].rfind("create ", 0) != 0) continue;
    const std::string name = log[i].substr(7);
    const auto f = rec.at("fsync " + name), c = rec.at("close " + name);
    CHECK_MESSAGE(f > static_cast<std::ptrdiff_t>(i), name);
    CHECK_MESSAGE(c > f, name);
    CHECK_MESSAGE(c < exchange, name);
    last_create = static_cast<std::ptrdiff_t>(i);
  }
  CHECK(log[static_cast<std::size_t>(last_create)] == "create STAGE/manifest.json");
  const auto stage_sync = rec.at("fsync-dir STAGE");
  CHECK(stage_sync > rec.at("close STAGE/manifest.json"));
  CHECK(stage_sync < exchange);
  // parent fsynced after the exchange, and only then the old version (now under the stage name)
  // removed
  std::ptrdiff_t parent_sync = -1;
  for (auto i = exchange + 1; i < static_cast<std::ptrdiff_t>(log.size()); ++i)
    if (log[static_cast<std::size_t>(i)].rfind("fsync-dir ", 0) == 0 &&
        log[static_cast<std::size_t>(i)] != "fsync-dir STAGE") {
      parent_sync = i;
      break;
    }
  REQUIRE(parent_sync > exchange);
  CHECK(rec.at("remove STAGE") > parent_sync);
  // the result: the new dataset, nothing left beside it
  const auto back = plare::io::load_dataset<double>(art);
  CHECK(back.observations() == make_dataset(2).observations());
  CHECK(siblings(art).empty());
  CHECK(plare::io::read_manifest(art, "plare.trajectories", 2)["generation"] == 2);
}

TEST_CASE(
    "commit without RENAME_EXCHANGE: two renames, the old version removed after the parent fsync") {
  plare_test::temp_dir d("fallback");
  const auto art = d.path / "art";
  plare::io::save_dataset(art, make_dataset(1));
  recording_fs rec(d.path);
  rec.can_exchange = false;
  plare::io::save_dataset(art, make_dataset(2), rec);
  const auto aside = rec.at("rename art STAGE.old"), in = rec.at("rename STAGE art");
  REQUIRE(aside >= 0);
  CHECK(in == aside + 1);
  CHECK(rec.at("remove STAGE.old") > in + 1);  // a directory fsync in between
  CHECK(plare::io::load_dataset<double>(art).observations() == make_dataset(2).observations());
  CHECK(siblings(art).empty());
}

TEST_CASE(
    "a full disk at any point of a write leaves the old artifact intact and no staging directory") {
  plare_test::temp_dir d("full");
  const auto art = d.path / "art";
  const auto old = make_dataset(1), next = make_dataset(2, 8);
  plare::io::save_dataset(art, old);
  const auto old_manifest = plare::io::read_manifest(art, "plare.trajectories", 2);
  for (std::uint64_t limit : {0ull, 100ull, 5000ull, 20000ull, 40000ull}) {
    CAPTURE(limit);
    recording_fs rec(d.path);
    rec.fail_after_bytes = limit;
    CHECK_THROWS_WITH_AS(plare::io::save_dataset(art, next, rec),
                         doctest::Contains("No space left on device"), plare::data_error);
    // named as the user knows it: a file of `art`, never the staging file
    try {
      plare::io::save_dataset(art, next, rec);
    } catch (const plare::io::write_error& e) {
      CHECK(fs::path(e.file()).parent_path() == art);
      CHECK(e.artifact() == art);
      CHECK(e.cause() == "write failed: No space left on device");
      CHECK(std::string(e.what()).find(".plare-stage-") == std::string::npos);
      CHECK(std::string(e.what()).find(art.string() + " is unchanged") != std::string::npos);
    }
    CHECK(rec.at("exchange STAGE art") < 0);
    CHECK(siblings(art).empty());
    const auto back = plare::io::load_dataset<double>(art);
    CHECK(back.observations() == old.observations());
    CHECK(plare::io::read_manifest(art, "plare.trajectories", 2) == old_manifest);
  }
}

TEST_CASE(
    "recovery on open: a complete staged version is taken, an incomplete one discarded, said in "
    "one line") {
  plare_test::temp_dir d("recover");
  const auto art = d.path / "art";
  plare::io::save_dataset(art, make_dataset(1));
  std::vector<std::string> said;
  plare::io::on_recovery([&](const std::string& s) { said.push_back(s); });

  SUBCASE("an incomplete stage (killed before its manifest) is removed; the artifact stays") {
    const auto stage = d.path / ".art.plare-stage-99999-0";
    fs::create_directories(stage);
    std::ofstream(stage / "observations.npy") << "half";
    CHECK(plare::io::load_dataset<double>(art).observations() == make_dataset(1).observations());
    CHECK(siblings(art).empty());
    REQUIRE(said.size() == 1);
    CHECK(said[0].find("removed 1 incomplete") != std::string::npos);
  }
  SUBCASE(
      "a complete stage of a newer generation (killed before the switch) becomes the artifact") {
    const auto other = d.path / "other";
    plare::io::save_dataset(other, make_dataset(2));
    plare::io::save_dataset(other, make_dataset(2));  // generation 2 > art's 1
    fs::rename(other, d.path / ".art.plare-stage-99999-1");
    CHECK(plare::io::load_dataset<double>(art).observations() == make_dataset(2).observations());
    CHECK(siblings(art).empty());
    REQUIRE(said.size() == 1);
    CHECK(said[0].find("took the complete version 2") != std::string::npos);
  }
  SUBCASE(
      "the old version left under the stage name after the switch is removed, the new one kept") {
    plare::io::save_dataset(art, make_dataset(3));  // generation 2 in art
    const auto other = d.path / "other";
    plare::io::save_dataset(other, make_dataset(1));  // generation 1: the superseded version
    fs::rename(other, d.path / ".art.plare-stage-99999-2");
    CHECK(plare::io::load_dataset<double>(art).observations() == make_dataset(3).observations());
    CHECK(siblings(art).empty());
  }
  SUBCASE(
      "killed between the fallback's two renames: no artifact, the newest complete sibling is "
      "taken") {
    const auto other = d.path / "other";
    plare::io::save_dataset(other, make_dataset(2));
    plare::io::save_dataset(other, make_dataset(2));
    fs::rename(art, d.path / ".art.plare-stage-99999-3.old");
    fs::rename(other, d.path / ".art.plare-stage-99999-3");
    CHECK(plare::io::load_dataset<double>(art).observations() == make_dataset(2).observations());
    CHECK(siblings(art).empty());
  }
  plare::io::on_recovery(nullptr);
}

TEST_CASE(
    "commit_directory (a forced run folder): stage fsynced, exchanged, parent fsynced, then the "
    "old one removed") {
  plare_test::temp_dir d("commit_dir");
  const auto run = d.path / "run", stage = d.path / ".run.plare-stage-99999-forced";
  fs::create_directories(run);
  std::ofstream(run / "run.json") << "old";
  fs::create_directories(stage);
  std::ofstream(stage / "run.json") << "new";
  recording_fs rec(d.path);
  plare::io::commit_directory(stage, run, rec);
  const std::vector<std::string> want = {"fsync-dir STAGE", "exchange STAGE run", "fsync-dir .",
                                         "remove STAGE", "fsync-dir ."};
  std::string logged;
  for (const auto& l : rec.log) logged += "[" + l + "] ";
  CHECK_MESSAGE(rec.log == want, logged);
  std::string text;
  std::ifstream(run / "run.json") >> text;
  CHECK(text == "new");
  CHECK(siblings(run).empty());
}

TEST_CASE(
    "a run folder's fallback replacement killed between its two renames: the old folder is put "
    "back") {
  plare_test::temp_dir d("recover_dir");
  const auto run = d.path / "run";
  // no run/, the old folder aside (".old"), the new one under the staging name; no manifests
  const auto old = d.path / ".run.plare-stage-99999-forced.old",
             next = d.path / ".run.plare-stage-99999-forced";
  fs::create_directories(old);
  std::ofstream(old / "run.json") << "old";
  fs::create_directories(next);
  std::ofstream(next / "run.json") << "new";
  const std::string said = plare::io::recover_artifact(run);
  CHECK(said.find("put back the version an interrupted replacement had moved aside") !=
        std::string::npos);
  std::string text;
  std::ifstream(run / "run.json") >> text;
  CHECK(text == "old");
  CHECK(siblings(run).empty());
}

TEST_CASE(
    "write_file_atomic: a temporary a kill left is removed; a failure names the file and leaves "
    "none") {
  plare_test::temp_dir d("atomic_file");
  const auto f = d.path / "run.json";
  std::ofstream(d.path / "run.json.plare-tmp-999999") << "{\"half";
  plare::io::write_file_atomic(f, "{}\n");
  CHECK(plare::io::stale_temporaries(d.path).empty());
  recording_fs rec(d.path);
  rec.fail_after_bytes = 1;
  try {
    plare::io::write_file_atomic(f, "{\"format\": \"plare.run\"}\n", rec);
    FAIL("the write did not fail");
  } catch (const plare::io::write_error& e) {
    CHECK(e.file() == f.string());
    CHECK(std::string(e.what()).find(f.string() + " is unchanged") != std::string::npos);
  }
  CHECK(plare::io::stale_temporaries(d.path).empty());
  std::string text;
  std::ifstream(f) >> text;
  CHECK(text == "{}");
}

TEST_CASE("every load verifies sizes and CRC-32C and names the file") {
  plare_test::temp_dir d("crc");
  const auto art = d.path / "art";
  plare::io::save_dataset(art, make_dataset(1));
  SUBCASE("a flipped byte in the data") {
    flip_byte(art / "observations.npy", 200);
    CHECK(load_error(art).find("observations.npy: field 'observations': checksum mismatch") !=
          std::string::npos);
  }
  SUBCASE("a flipped byte in the states") {
    flip_byte(art / "states.npy", fs::file_size(art / "states.npy") - 3);
    CHECK(load_error(art).find("states.npy: field 'states': checksum mismatch") !=
          std::string::npos);
  }
  SUBCASE("bytes appended") {
    std::ofstream(art / "actions.npy", std::ios::app) << "xx";
    CHECK(load_error(art).find("actions.npy: field 'actions': has ") != std::string::npos);
  }
  SUBCASE("a file the manifest does not list") {
    auto m = plare::io::read_manifest(art, "plare.trajectories", 2);
    m["files"].erase("success.npy");
    plare::io::write_manifest(art, m);
    CHECK(load_error(art).find("does not list success.npy") != std::string::npos);
  }
}

TEST_CASE("NaN or infinity in a loaded float array is an error naming file, row and column") {
  plare_test::temp_dir d("nan");
  auto ds = make_dataset(1);
  auto raw = ds.raw();
  (*raw.observations)[static_cast<std::size_t>(7 * ds.observation_dim() + 2)] = std::nan("");
  plare::io::save_dataset(d.path / "a", ds);
  CHECK(
      load_error(d.path / "a")
          .find(
              "observations.npy: field 'observations': non-finite value nan at row 7, column 2") !=
      std::string::npos);
  auto ds2 = make_dataset(1);
  (*ds2.raw().rewards)[11] = INFINITY;
  plare::io::save_dataset(d.path / "b", ds2);
  CHECK(load_error(d.path / "b")
            .find("rewards.npy: field 'rewards': non-finite value inf at row 11") !=
        std::string::npos);
}

TEST_CASE("one writer per output: a second process is refused while the first holds the lock") {
  plare_test::temp_dir d("lock");
  const auto art = d.path / "art";
  int to_parent[2];
  REQUIRE(::pipe(to_parent) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    auto l = plare::io::artifact_lock::acquire(art);
    (void)!::write(to_parent[1], "x", 1);
    ::sleep(30);  // killed by the parent
    ::_exit(0);
  }
  char c = 0;
  REQUIRE(::read(to_parent[0], &c, 1) == 1);
  const std::string busy = "is being written by another process (pid " + std::to_string(pid) + ")";
  CHECK_THROWS_WITH_AS(plare::io::artifact_lock::acquire(art), doctest::Contains(busy.c_str()),
                       plare::usage_error);
  CHECK_THROWS_AS(plare::io::save_dataset(art, make_dataset(1)), plare::usage_error);
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  // the kernel dropped the dead holder's lock
  CHECK_NOTHROW(plare::io::save_dataset(art, make_dataset(1)));
  // the same process may take it twice (a command holding its output commits into it)
  auto a = plare::io::artifact_lock::acquire(art);
  CHECK_NOTHROW(plare::io::save_dataset(art, make_dataset(2)));
  ::close(to_parent[0]);
  ::close(to_parent[1]);
}

TEST_CASE(
    "preference datasets record their dataset's digest; the digest follows content, not path or "
    "generation") {
  plare_test::temp_dir d("digest");
  plare::io::save_dataset(d.path / "a", make_dataset(1));
  plare::io::save_dataset(d.path / "b", make_dataset(1));
  plare::io::save_dataset(d.path / "b", make_dataset(1));
  plare::io::save_dataset(d.path / "c", make_dataset(2));
  plare::io::artifact_info a, b, c;
  (void)plare::io::load_dataset<double>(d.path / "a", &a);
  (void)plare::io::load_dataset<double>(d.path / "b", &b);
  (void)plare::io::load_dataset<double>(d.path / "c", &c);
  CHECK(a.digest.size() == 8);
  CHECK(a.digest == b.digest);
  CHECK(a.digest != c.digest);
  plare::preference_dataset p;
  p.records.push_back({{{0, 0, 4}, {1, 0, 4}}, plare::label::first(), "t", "1"});
  plare::io::save_preferences(d.path / "p", p,
                              {{"dataset", {{"path", "a"}, {"digest", a.digest}}}});
  plare::io::artifact_info pi;
  (void)plare::io::load_preferences(d.path / "p", &pi);
  CHECK(pi.manifest["inputs"]["dataset"]["digest"] == a.digest);
}

// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <cstdlib>
#include <fstream>
#include <limits>
#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/io/dataset_io.hpp>

#include "io_test_util.hpp"

namespace fs = std::filesystem;

namespace {
plare::trajectory_dataset<double> small_dataset() {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 6;
  opt.mix = {{"expert", 0.5}, {"biased", 0.5}};
  plare::rng g(11);
  auto ds = plare::generate_dataset(reg.find("point-mass"), env, opt, g);
  ds.generator_json = R"({"seed": 11})";
  ds.extras()["doubled"] = ds.observations() * 2.0;
  return ds;
}
std::string error_of(const fs::path& dir) {
  try {
    (void)plare::io::load_dataset<float>(dir);
  } catch (const plare::format_error& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("trajectory datasets round-trip bit for bit, float32 and float64") {
  plare_test::temp_dir d("ds");
  const auto ds = small_dataset();
  plare::io::save_dataset(d.path / "f64", ds);
  const auto back = plare::io::load_dataset<double>(d.path / "f64");
  CHECK(back.episode_count() == ds.episode_count());
  CHECK(back.observations() == ds.observations());
  CHECK(back.actions() == ds.actions());
  CHECK(back.rewards() == ds.rewards());
  CHECK(back.states() == ds.states());
  CHECK(back.step_success() == ds.step_success());
  CHECK(back.episode_success() == ds.episode_success());
  CHECK(back.extras().at("doubled") == ds.extras().at("doubled"));
  CHECK(back.task == "point-mass");
  CHECK(back.generator_json.find("\"seed\":11") != std::string::npos);
  // a float dataset stores float32; the double loader converts
  plare::trajectory_dataset<float> f(ds.observation_dim(), ds.action_dim(), ds.state_dim());
  for (plare::index e = 0; e < ds.episode_count(); ++e) {
    const auto sp = ds.episode(e);
    std::vector<std::uint8_t> succ(ds.step_success().begin() + sp.begin,
                                   ds.step_success().begin() + sp.begin + sp.length);
    f.add_episode(ds.observations().middleCols(sp.begin, sp.length),
                  ds.actions().middleCols(sp.begin, sp.length),
                  ds.rewards().middleCols(sp.begin, sp.length).transpose(),
                  ds.states().middleCols(sp.begin, sp.length), succ);
  }
  plare::io::save_dataset(d.path / "f32", f);
  const auto g = plare::io::load_dataset<double>(d.path / "f32");
  CHECK(g.observations().isApprox(ds.observations(), 1e-6));
}

TEST_CASE("numpy reads a saved dataset with its natural (steps, dim) layout") {
  const std::string py = plare_test::numpy_python();
  if (py.empty()) {
    MESSAGE("python3-numpy not found: skipped");
    return;
  }
  plare_test::temp_dir d("dsnp");
  const auto ds = small_dataset();
  plare::io::save_dataset(d.path, ds);
  const std::string script =
      "import numpy as np, sys, json; d = sys.argv[1]; m = json.load(open(d + '/manifest.json')); "
      "o = np.load(d + '/observations.npy'); s = np.load(d + '/episode_starts.npy'); "
      "assert o.shape == (m['steps'], 4), o.shape; assert s[-1] == m['steps']; "
      "print('%.17g %.17g' % (o[7, 1], o[60, 2]))";
  const std::string out = (d.path / "py.txt").string();
  REQUIRE(std::system((py + " -c \"" + script + "\" " + d.path.string() + " > " + out).c_str()) ==
          0);
  std::ifstream in(out);
  double a = 0, b = 0;
  in >> a >> b;
  CHECK(a == ds.observations()(1, 7));
  CHECK(b == ds.observations()(2, 60));
}

TEST_CASE("dataset errors name the file and the field") {
  plare_test::temp_dir d("dserr");
  const auto ds = small_dataset();
  plare::io::save_dataset(d.path, ds);
  SUBCASE("missing file") {
    fs::remove(d.path / "actions.npy");
    CHECK(error_of(d.path).find("actions.npy: field 'actions': file is missing") !=
          std::string::npos);
  }
  SUBCASE("truncated array") {
    fs::resize_file(d.path / "states.npy", fs::file_size(d.path / "states.npy") - 8);
    CHECK(error_of(d.path).find("states.npy: field 'states': truncated") != std::string::npos);
  }
  SUBCASE("dimension mismatch against the manifest") {
    std::vector<float> bad(static_cast<std::size_t>(ds.step_count()) * 3, 0.f);
    plare::io::write_npy(d.path / "observations.npy", std::span<const float>(bad),
                         {ds.step_count(), 3});
    CHECK(error_of(d.path).find(
              "field 'observations': dimension mismatch: shape (300, 3), expected (300, 4)") !=
          std::string::npos);
  }
  SUBCASE("unknown format version") {
    auto m = plare::io::read_manifest(d.path, "plare.trajectories",
                                      plare::io::trajectories_format_version);
    m["format_version"] = 7;
    plare::io::write_manifest(d.path, m);
    CHECK(error_of(d.path).find("manifest.json: field 'format_version': unknown version 7") !=
          std::string::npos);
  }
  SUBCASE("wrong format") {
    auto m = plare::io::read_manifest(d.path, "plare.trajectories",
                                      plare::io::trajectories_format_version);
    m["format"] = "plare.preferences";
    plare::io::write_manifest(d.path, m);
    CHECK(error_of(d.path).find(
              "field 'format': is \"plare.preferences\", expected \"plare.trajectories\"") !=
          std::string::npos);
  }
  SUBCASE("missing manifest field") {
    auto m = plare::io::read_manifest(d.path, "plare.trajectories",
                                      plare::io::trajectories_format_version);
    m.erase("action_dim");
    plare::io::write_manifest(d.path, m);
    CHECK(error_of(d.path).find("field 'action_dim': missing") != std::string::npos);
  }
  SUBCASE("missing directory") {
    CHECK(error_of(d.path / "nowhere").find("directory does not exist") != std::string::npos);
  }
}

TEST_CASE("preference datasets round-trip and reject bad labels") {
  plare_test::temp_dir d("prefs");
  plare::preference_dataset p;
  p.source_dataset = "data/pm";
  p.settings_json = R"({"teacher": "oracle"})";
  p.records.push_back({{{0, 1, 4}, {2, 0, 4}}, plare::label::second(), "oracle(return)", ""});
  p.records.push_back(
      {{{1, 3, 4}, {0, 0, 4}}, plare::label::equal(), "vlm", "both look the same\n-1"});
  p.records.push_back(
      {{{5, 2, 4}, {3, 1, 4}}, plare::label::first(), "vlm", "clip 1 \"opens\" it"});
  plare::io::save_preferences(d.path, p);
  const auto q = plare::io::load_preferences(d.path);
  REQUIRE(q.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(q.records[i].pair == p.records[i].pair);
    CHECK(q.records[i].value == p.records[i].value);
    CHECK(q.records[i].teacher == p.records[i].teacher);
    CHECK(q.records[i].raw == p.records[i].raw);
  }
  CHECK(q.counts().equal == 1);
  std::vector<std::int8_t> bad = {0, 3, 1};
  plare::io::write_npy(d.path / "labels.npy", std::span<const std::int8_t>(bad), {3});
  // the manifest's checksum catches the changed file first, naming it
  CHECK_THROWS_WITH_AS(plare::io::load_preferences(d.path),
                       doctest::Contains("labels.npy: field 'labels': checksum mismatch"),
                       plare::format_error);
  // without a file list (a version-1 manifest), the label values themselves are checked
  auto m =
      plare::io::read_manifest(d.path, "plare.preferences", plare::io::preferences_format_version);
  m.erase("files");
  m["format_version"] = 1;
  plare::io::write_manifest(d.path, m);
  CHECK_THROWS_WITH_AS(plare::io::load_preferences(d.path),
                       doctest::Contains("field 'label': value 3 is not 0, 1 or -1"),
                       plare::format_error);
}

// issue 22: manifests the manifest fuzzer (tests/fuzz/fuzz_manifest.cpp) reached; each crashed
// (a signed overflow, an Eigen assertion) or misread before
TEST_CASE("fuzz regressions: manifest sizes that overflowed or mapped negative rows") {
  plare_test::temp_dir d("dsfuzz");
  plare::io::save_dataset(d.path, small_dataset());
  auto m = plare::io::read_manifest(d.path, "plare.trajectories",
                                    plare::io::trajectories_format_version);
  m.erase("files");  // a manifest without a file list, so only the values are checked
  const std::string mf = (d.path / "manifest.json").string();
  SUBCASE("episodes = 2^63 - 1 (episodes + 1 overflowed)") {
    m["episodes"] = std::numeric_limits<std::int64_t>::max();
    plare::io::write_manifest(d.path, m);
    CHECK(error_of(d.path) == "plare: " + mf +
                                  ": field 'episodes': is 9223372036854775807, more than the 300 "
                                  "steps (every episode has at least one)");
  }
  SUBCASE("an extra array of -1 rows (read as 'any', then an Eigen map of -1 rows)") {
    m["extras"]["doubled"]["rows"] = -1;
    plare::io::write_manifest(d.path, m);
    CHECK(error_of(d.path) ==
          "plare: " + mf + ": field 'extras.doubled.rows': must be positive, is -1");
  }
}

TEST_CASE("fuzz regressions: a label code past int is not read as a valid code") {
  plare_test::temp_dir d("prefsfuzz");
  plare::preference_dataset p;
  p.records.push_back({{{0, 1, 4}, {2, 0, 4}}, plare::label::second(), "oracle", ""});
  plare::io::save_preferences(d.path, p);
  // 2^32 + 1 was cast to int, 1: the label "second"
  const std::vector<std::int64_t> bad = {(std::int64_t{1} << 32) + 1};
  plare::io::write_npy(d.path / "labels.npy", std::span<const std::int64_t>(bad), {1});
  auto m =
      plare::io::read_manifest(d.path, "plare.preferences", plare::io::preferences_format_version);
  m.erase("files");
  plare::io::write_manifest(d.path, m);
  CHECK_THROWS_WITH_AS(
      plare::io::load_preferences(d.path),
      doctest::Contains("labels.npy [0]: field 'label': value 4294967297 is not 0, "
                        "1 or -1"),
      plare::format_error);
}

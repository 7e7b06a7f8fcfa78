// SPDX-License-Identifier: MIT
// Checkpoints: bit-exact resume, shape / version / scalar errors naming file and field.
#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>
#include <functional>
#include <fstream>
#include <limits>
#include <plare/io/checkpoint.hpp>

#include "learn_test_util.hpp"

namespace fs = std::filesystem;

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace checkpoint_test {
namespace {
plare::train_config small_config() {
  plare::train_config c;
  c.hidden = {16, 8};
  c.dropout = 0.25;
  c.batch = 8;
  c.steps = 30;
  c.bc_steps = 10;
  c.warmup_steps = 15;
  c.lr = 1e-3;
  c.seed = 77;
  return c;
}
fs::path scratch(const std::string& name) {
  const fs::path p = fs::path(PLARE_TEST_BINARY_DIR) / "checkpoint_test" / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}
template <class T, class U>
bool same_bits(const T& a, const U& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
}
}  // namespace

TEST_CASE(
    "checkpoint: a run stopped at step k and resumed from disk equals an unbroken run (memcmp)") {
  const auto ds = plare_test::point_mass_data<float>(20, 3);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 40, 8, 4), plare::soft_equal{});
  plare::trainer<float> full(small_config(), ds, pairs);
  full.run();
  for (plare::index k : {4, 10, 17}) {
    CAPTURE(k);
    const auto dir = scratch("resume" + std::to_string(k));
    {
      auto c = small_config();
      c.steps = k;  // a run that stops at k
      plare::trainer<float> first(c, ds, pairs);
      plare::io::checkpoint_every<float> saver(1000, dir, {{"note", "test"}});
      first.run(saver);
      CHECK(saver.saved == k);
    }
    auto c = plare::io::read_checkpoint_config(dir);
    CHECK(c.steps == k);
    CHECK(c.seed == 77);
    c.steps = small_config().steps;  // extend to the full length
    plare::trainer<float> resumed(c, ds, pairs);
    plare::io::load_checkpoint(dir, resumed);
    CHECK(resumed.step() == k);
    resumed.run();
    CHECK(same_bits(full.policy().parameters(), resumed.policy().parameters()));
    CHECK(same_bits(full.optimizer().first_moment(), resumed.optimizer().first_moment()));
    CHECK(same_bits(full.optimizer().second_moment(), resumed.optimizer().second_moment()));
    const auto manifest = plare::io::read_checkpoint_manifest(dir);
    CHECK(manifest["extra"]["note"] == "test");
    CHECK(manifest["phase"] == (k < 10 ? "bc" : "cpl"));
  }
}

TEST_CASE("checkpoint: load_policy gives the trained policy") {
  const auto ds = plare_test::point_mass_data<double>(10, 5);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 20, 8, 6), plare::soft_equal{});
  auto c = small_config();
  c.steps = 5;
  plare::trainer<double> t(c, ds, pairs);
  t.run();
  const auto dir = scratch("policy");
  plare::io::save_checkpoint(dir, t);
  const auto p = plare::io::load_policy<double>(dir);
  CHECK(same_bits(p.parameters(), t.policy().parameters()));
  CHECK_THROWS_WITH_AS(plare::io::load_policy<float>(dir), doctest::Contains("precision"),
                       plare::format_error);
}

TEST_CASE(
    "checkpoint: another shape, version or truncated file is an error naming file and field") {
  const auto ds = plare_test::point_mass_data<float>(10, 7);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 20, 8, 8), plare::soft_equal{});
  auto c = small_config();
  c.steps = 3;
  plare::trainer<float> t(c, ds, pairs);
  t.run();
  const auto dir = scratch("errors");
  plare::io::save_checkpoint(dir, t);

  auto other = c;
  other.hidden = {16, 16};
  plare::trainer<float> wrong_shape(other, ds, pairs);
  try {
    plare::io::load_checkpoint(dir, wrong_shape);
    FAIL("loaded into another shape");
  } catch (const plare::format_error& e) {
    CHECK(e.field() == "networks.policy.hidden");
    CHECK(e.file().find("manifest.json") != std::string::npos);
  }

  // a manifest of a future version
  auto j = plare::io::read_checkpoint_manifest(dir);
  j["format_version"] = 99;
  plare::io::write_manifest(dir, j);
  try {
    plare::io::load_policy<float>(dir);
    FAIL("loaded a future version");
  } catch (const plare::format_error& e) {
    CHECK(e.field() == "format_version");
  }
  j["format_version"] = plare::io::checkpoint_format_version;
  plare::io::write_manifest(dir, j);

  // parameters.npy of the wrong length
  std::vector<float> shorter(10, 0.0f);
  plare::io::write_npy(dir / "parameters.npy", std::span<const float>(shorter), {10});
  try {
    plare::io::load_policy<float>(dir);
    FAIL("loaded a short parameter file");
  } catch (const plare::format_error& e) {
    CHECK(e.field() == "parameters");
    CHECK(e.file().find("parameters.npy") != std::string::npos);
  }
  CHECK_THROWS_AS(plare::io::load_policy<float>(scratch("missing")), plare::format_error);
}

TEST_CASE("checkpoint format 1 (policy fields at the top level, no file list) is still read") {
  const auto ds = plare_test::point_mass_data<float>(10, 7);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 20, 8, 8), plare::soft_equal{});
  auto c = small_config();
  c.steps = 12;
  plare::trainer<float> t(c, ds, pairs);
  t.run();
  const auto dir = scratch("v1");
  plare::io::save_checkpoint(dir, t);
  // rewrite the manifest as release 0.1 wrote it
  auto j = plare::io::read_checkpoint_manifest(dir);
  CHECK(j["format_version"] == 2);
  CHECK(j["precision"] == "float32");
  const auto net = j["networks"]["policy"];
  plare::io::json v1 = j;
  for (const char* k : {"networks", "precision", "files", "generation", "inputs"}) v1.erase(k);
  v1["format_version"] = 1;
  v1["scalar"] = "float32";
  for (const char* k : {"observation_dim", "action_dim", "hidden", "dropout", "parameter_count"})
    v1[k] = net[k];
  v1["adam_step"] = net["optimizer"]["step"];
  v1["adam_lr"] = net["optimizer"]["lr"];
  plare::io::write_manifest(dir, v1);
  plare::trainer<float> resumed(c, ds, pairs);
  plare::io::load_checkpoint(dir, resumed);
  CHECK(resumed.step() == 12);
  CHECK(same_bits(resumed.policy().parameters(), t.policy().parameters()));
  CHECK(same_bits(resumed.optimizer().first_moment(), t.optimizer().first_moment()));
  CHECK(same_bits(plare::io::load_policy<float>(dir).parameters(), t.policy().parameters()));
}

TEST_CASE("checkpoint: a flipped byte or a NaN in the parameters names the file") {
  const auto ds = plare_test::point_mass_data<float>(10, 7);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 20, 8, 8), plare::soft_equal{});
  auto c = small_config();
  c.steps = 3;
  plare::trainer<float> t(c, ds, pairs);
  t.run();
  const auto dir = scratch("flip");
  plare::io::save_checkpoint(dir, t);
  {
    std::fstream f(dir / "adam_v.npy", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x55');
  }
  plare::trainer<float> r(c, ds, pairs);
  CHECK_THROWS_WITH_AS(plare::io::load_checkpoint(dir, r),
                       doctest::Contains("adam_v.npy: field 'adam_v': checksum mismatch"),
                       plare::data_error);
  // a NaN written with a matching checksum (a diverged run saved by other code) is still refused
  t.policy().parameters()[5] = std::numeric_limits<float>::quiet_NaN();
  plare::io::save_checkpoint(dir, t);
  CHECK_THROWS_WITH_AS(plare::io::load_policy<float>(dir),
                       doctest::Contains("non-finite value nan at row 5"), plare::data_error);
}

// issue 22: the sizes of a checkpoint's policy come from its manifest; load_policy allocated a
// policy of them before looking at the parameters (hidden = [10^5, 10^5]: 40 GB; 2^40: a
// signed overflow of the parameter count), and a non-string "parameters" escaped as nlohmann's
// error
TEST_CASE("fuzz regressions: checkpoint sizes are checked before a policy of them is allocated") {
  const auto ds = plare_test::point_mass_data<float>(6, 3);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 10, 8, 3), plare::soft_equal{});
  auto c = small_config();
  c.steps = 2;
  plare::trainer<float> t(c, ds, pairs);
  t.run();
  const auto dir = scratch("fuzz_sizes");
  plare::io::save_checkpoint(dir, t);
  const auto good = plare::io::read_checkpoint_manifest(dir);
  const std::string mf = (dir / "manifest.json").string();
  auto error_of = [&](const std::function<void(plare::io::json&)>& edit) {
    auto j = good;
    edit(j["networks"]["policy"]);
    plare::io::write_manifest(dir, j);
    try {
      (void)plare::io::load_policy<float>(dir);
    } catch (const plare::data_error& e) {
      CHECK(e.file() == mf);
      return e.field() + ": " + e.reason();
    }
    return std::string("no error");
  };
  const auto obs = std::to_string(ds.observation_dim()), act = std::to_string(ds.action_dim());
  CHECK(error_of([](plare::io::json& p) {
          p["hidden"] = {100000, 100000};
        }) == "networks.policy.parameter_count: is " +
                  good["networks"]["policy"]["parameter_count"].dump() + ", the layer sizes (" +
                  obs + ", 100000,100000, " + act + ") have " +
                  std::to_string((ds.observation_dim() + 1) * 100000 + 100001LL * 100000 +
                                 100001LL * ds.action_dim()));
  CHECK(error_of([](plare::io::json& p) {
          p["hidden"] = {std::int64_t{1} << 40, std::int64_t{1} << 40};
        }) == "networks.policy.hidden: the layer sizes (" + obs +
                  ", 1099511627776,1099511627776, " + act + ") need more than 2^40 parameters");
  // parameter_count agreeing with sizes the file does not hold: the parameters file says so
  CHECK(error_of([](plare::io::json& p) {
          p["hidden"] = {100000};
          p["parameter_count"] = 0;
        }).find("networks.policy.parameter_count: is 0") == 0);
  CHECK(error_of([](plare::io::json& p) { p["parameters"] = 7; }) ==
        "networks.policy.parameters: is not a string (value 7)");
  // the unchanged manifest still loads
  plare::io::write_manifest(dir, good);
  CHECK(same_bits(plare::io::load_policy<float>(dir).parameters(), t.policy().parameters()));
}
}  // namespace checkpoint_test

// SPDX-License-Identifier: MIT
// Behaviour pinned across the registries / error-model change (issue 11): the same commands
// with the same seeds give the datasets, labels, weights and success rates recorded with the
// program as it was before (main at e5e989c, Release, the compiler's default x86-64 target). The
// pinned parameter files are in tests/cli/data/.
//
// Datasets and labels are compared byte for byte. Weights and success rates are compared bit for
// bit when the program is built as the pins were (`plare version`: isa sse2, no OpenMP, i.e.
// -DPLARE_NATIVE=OFF -DPLARE_OPENMP=OFF); a program built with -march=native (FMA, AVX) or OpenMP
// rounds differently, so there the weights are compared within 1e-4 (measured: 9e-8 with
// AVX-512, FMA and two OpenMP threads), the success rates within one episode and the returns
// within 1e-4 relative.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <plare/io/npy.hpp>
#include <plare/label/crc32c.hpp>
#include <string>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {
std::string crc_of(const fs::path& p) {
  const std::string bytes = slurp_binary(p);
  REQUIRE_MESSAGE(!bytes.empty(), p.string());
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", plare::detail::crc32c(bytes));
  return buf;
}

nlohmann::json json_of(const run_result& r) {
  REQUIRE_MESSAGE(r.code == 0, r.err);
  return last_json_line(r.out);
}

/// Equal JSON; numbers within a relative `tolerance` (calibrated noise settings are computed).
bool same_json(const nlohmann::json& a, const nlohmann::json& b, double tolerance) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    return x == y || std::abs(x - y) <= tolerance * std::max(std::abs(x), std::abs(y));
  }
  if (a.type() != b.type() || a.size() != b.size()) return false;
  if (a.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it)
      if (!b.contains(it.key()) || !same_json(it.value(), b.at(it.key()), tolerance)) return false;
    return true;
  }
  if (a.is_array()) {
    for (std::size_t i = 0; i < a.size(); ++i)
      if (!same_json(a[i], b[i], tolerance)) return false;
    return true;
  }
  return a == b;
}

/// The trained parameters against the pinned ones: bit for bit on the pins' build, else close.
void check_parameters(const fs::path& checkpoint, const std::string& pinned_name,
                      const std::string& pinned_crc, bool exact_build) {
  const fs::path got = checkpoint / "parameters.npy";
  const fs::path want = fs::path(PLARE_TEST_SOURCE_DIR) / "cli" / "data" / pinned_name;
  CHECK(crc_of(want) == pinned_crc);  // the pinned file itself is the one recorded
  if (exact_build) {
    CHECK(crc_of(got) == pinned_crc);
    return;
  }
  const auto a = plare::io::read_npy<double>(got, "parameters"),
             b = plare::io::read_npy<double>(want, "parameters");
  REQUIRE(a.data.size() == b.data.size());
  double worst = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i)
    worst = std::max(worst, std::abs(a.data[i] - b.data[i]));
  CHECK(worst < 1e-4);  // measured with -march=native (AVX-512, FMA) and OpenMP: 9e-8
}
}  // namespace

TEST_CASE("same seeds, same datasets, labels, weights and success rates as before the registries") {
  const auto version = json_of(run("version --json"));
  // the pins' build: no vector extension beyond SSE2 (no FMA, no AVX) and no OpenMP
  const auto& build = version.at("build");
  const std::string isa = build.value("isa", std::string("sse2"));
  const bool exact_build = (isa == "sse2" || isa == "generic") && !build.value("openmp", false);
  INFO("build: " << version.dump());

  temp_dir d;
  const std::string D = d.path.string();
  const auto gen =
      json_of(run("generate --task point-mass --episodes 60 --seed 4 --out " + D + "/pm --json"));
  CHECK(gen["steps"] == 3000);
  for (const auto& [file, crc] :
       std::vector<std::pair<std::string, std::string>>{{"observations.npy", "24a503e0"},
                                                        {"actions.npy", "85cad659"},
                                                        {"rewards.npy", "8d335ed7"}}) {
    CAPTURE(file);
    CHECK(crc_of(fs::path(D) / "pm" / file) == crc);
  }

  struct label_case {
    std::string out, args;
    int first, second, equal;
    std::string pairs_crc, labels_crc;
    std::string settings;  ///< what the label store and manifest record, without the dataset path
  };
  const std::vector<label_case> labels = {
      {"noisy",
       "--pairs 400 --segment-length 25 --layout uniform --frames plare --teacher noisy --score "
       "return "
       "--accuracy 0.7002 --equal-rate 0.0303 --seed 2",
       216, 169, 15, "bfd8b095", "d357f0f8",
       R"json({"dataset":{"action_dim":2,"crc32c":"bd507390","episodes":60,"observation_dim":4,"scalar":"float64","state_dim":5,"states_crc32c":"dc7efed3","steps":3000},"extra":{"layout":"uniform","teacher_options":{"calibrated_to":{"accuracy":0.7002,"equal_rate":0.0303,"pairs":5000},"noise":{"equal_threshold":0.06004577875137329,"flip":0.0,"position_bias":0.0,"temperature":4.432297105004219},"score":"return","teacher":"noisy","tolerance":0.0}},"frame_selector":"subset(uniform(8);0,4,7)","pairs":400,"sampler":"uniform(length=25,seed=2)","seed":2,"teacher":"noisy(oracle(return);T=4.432297,eq=0.060046,flip=0.000000,bias=0.000000)"})json"},
      {"oracle",
       "--pairs 200 --segment-length 25 --layout cpl --frames first-middle-last --teacher oracle "
       "--score expert --tolerance 0.5 --seed 3",
       70, 103, 27, "4aa4457a", "66f55015",
       R"json({"dataset":{"action_dim":2,"crc32c":"bd507390","episodes":60,"observation_dim":4,"scalar":"float64","state_dim":5,"states_crc32c":"dc7efed3","steps":3000},"extra":{"layout":"cpl","teacher_options":{"score":"expert","teacher":"oracle","tolerance":0.5}},"frame_selector":"first-middle-last","pairs":200,"sampler":"fixed(n=200,crc32c=b178d7d4)","seed":3,"teacher":"oracle(agreement(expert))"})json"},
      {"noisy2",
       "--pairs 150 --segment-length 20 --layout uniform --frames all --teacher noisy --score "
       "return "
       "--temperature 1 --equal-threshold 0.1 --flip 0.05 --position-bias 0.1 --seed 5",
       77, 66, 7, "cbfa0a37", "9c08caae",
       R"json({"dataset":{"action_dim":2,"crc32c":"bd507390","episodes":60,"observation_dim":4,"scalar":"float64","state_dim":5,"states_crc32c":"dc7efed3","steps":3000},"extra":{"layout":"uniform","teacher_options":{"noise":{"equal_threshold":0.1,"flip":0.05,"position_bias":0.1,"temperature":1.0},"score":"return","teacher":"noisy","tolerance":0.0}},"frame_selector":"all","pairs":150,"sampler":"uniform(length=20,seed=5)","seed":5,"teacher":"noisy(oracle(return);T=1.000000,eq=0.100000,flip=0.050000,bias=0.100000)"})json"},
  };
  for (const auto& c : labels) {
    CAPTURE(c.out);
    const auto j = json_of(run("label --dataset " + D + "/pm " + c.args + " --out " + D + "/" +
                               c.out + " --json --quiet"));
    CHECK(j["first"] == c.first);
    CHECK(j["second"] == c.second);
    CHECK(j["equal"] == c.equal);
    CHECK(crc_of(fs::path(D) / c.out / "pairs.npy") == c.pairs_crc);
    CHECK(crc_of(fs::path(D) / c.out / "labels.npy") == c.labels_crc);
    // the settings decide whether an existing store may be resumed: unchanged, old stores resume
    std::ifstream in(fs::path(D) / c.out / "manifest.json");
    auto settings = nlohmann::json::parse(in).at("settings");
    settings["dataset"].erase("path");
    CHECK(same_json(settings, nlohmann::json::parse(c.settings), exact_build ? 0.0 : 1e-9));
  }

  const std::string T =
      " --hidden 32,32 --dropout 0.25 --alpha 0.1 --bias 0.5 --discount 1 --bc-coeff 0 --bc-data "
      "all --batch 16 --lr 1e-3 "
      "--weight-decay 0 --checkpoint-every 1000 --eval-episodes 20 --seed 1 --json --quiet"
      " --val-fraction 0";  // issue 25 holds out 10% of the labels by default; 0 trains on all, as
                            // before
  struct train_case {
    std::string out, args;
    std::string params_crc;
    double success, mean_return;  ///< plare eval of the checkpoint: 30 episodes, seed 7
  };
  const std::vector<train_case> trains = {
      {"cpl_ignore",
       "--labels " + D +
           "/noisy --algo cpl --filter ignore-equal --steps 300 --bc-steps 100 --warmup 50",
       "b4cf59f7", 0.1, 39.932685786354355},
      {"cpl_soft",
       "--labels " + D +
           "/noisy --algo cpl --filter soft-equal --steps 200 --bc-steps 0 --warmup 0",
       "35f616d2", 0.0, 33.72435683618416},
      {"bc_drop",
       "--labels " + D +
           "/oracle --algo bc --filter drop-equal --steps 200 --bc-steps 0 --warmup 0",
       "98f26156", 0.0, 36.62577104604737},
  };
  for (const auto& c : trains) {
    CAPTURE(c.out);
    const auto j =
        json_of(run("train --dataset " + D + "/pm " + c.args + T + " --out " + D + "/" + c.out));
    CHECK(j["steps"] == (c.out == "cpl_ignore" ? 300 : 200));
    check_parameters(fs::path(D) / c.out / "checkpoint", c.out + "_parameters.npy", c.params_crc,
                     exact_build);
    // success rate and return of the trained policy on fixed episodes (train's own final
    // evaluation seeds changed with issue 9, plare eval's did not)
    const auto ev = json_of(run("eval --task point-mass --policy " + D + "/" + c.out +
                                "/checkpoint --episodes 30 --seed 7 --json --quiet"));
    if (exact_build) {
      CHECK(ev["success_rate"].get<double>() == c.success);
      CHECK(ev["mean_return"].get<double>() == c.mean_return);
    } else {
      CHECK(std::abs(ev["success_rate"].get<double>() - c.success) <= 0.034);  // one episode of 30
      CHECK(std::abs(ev["mean_return"].get<double>() - c.mean_return) <=
            1e-4 * std::abs(c.mean_return));
    }
  }
}

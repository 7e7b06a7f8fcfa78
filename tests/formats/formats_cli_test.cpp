// SPDX-License-Identifier: MIT
// The formats as a user meets them (issue 21): plare export / import / info / train / label on
// .npz and HDF5 files, real processes and real files.
#include <doctest/doctest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "../cli/cli_test_util.hpp"
#include "formats_test_util.hpp"

namespace {
namespace fs = std::filesystem;
using plare_cli_test::last_json_line;

struct in_dir {
  fs::path dir;
  plare_cli_test::run_result operator()(const std::string& args) const {
    return plare_cli_test::run_program("cd " + dir.string() + " && " + PLARE_CLI_PATH, args);
  }
};
const std::string train_common =
    "--algo cpl --hidden 16,16 --dropout 0.1 --steps 30 --bc-steps 10 --warmup 10 --batch 8 --seed "
    "3 --eval-episodes 0 "
    "--val-fraction 0 --quiet";
}  // namespace

TEST_CASE(
    "plare export cpl-npz, info and train on the file, labels carried, VLM teachers refused") {
  plare_formats_test::temp_dir d("fmtcli");
  const in_dir plare{d.path};
  REQUIRE(plare("generate --task point-mass --episodes 40 --seed 1 --mix expert=0.5,biased=0.5 "
                "--out data --quiet")
              .code == 0);
  REQUIRE(plare("label --dataset data --pairs 60 --segment-length 16 --layout cpl --seed 2 "
                "--teacher oracle --score expert "
                "--out labels --quiet")
              .code == 0);
  const auto ex =
      plare("export --format cpl-npz --dataset data --labels labels --out mw.npz --json");
  INFO(ex.out, ex.err);
  REQUIRE(ex.code == 0);
  CHECK(last_json_line(ex.out)["segments"] == 120);
  // a second export to the same path is refused without --force
  const auto again = plare("export --format cpl-npz --dataset data --labels labels --out mw.npz");
  CHECK(again.code == 2);
  CHECK(again.err.find("--out") != std::string::npos);
  CHECK(plare("export --format cpl-npz --dataset data --labels labels --out mw.npz --force").code ==
        0);

  const auto info = plare("info --dataset mw.npz --json");
  INFO(info.err);
  REQUIRE(info.code == 0);
  const auto s = last_json_line(info.out);
  CHECK(s["format"] == "cpl-npz");
  CHECK(s["segments"] == 120);
  CHECK(s["segment_length"] == 16);
  CHECK(s["labels"]["key"] == "vlm_label");
  CHECK(s["labels"]["pairs"] == 60);

  // training on the file's own labels gives the weights training on the directory gives
  const auto a =
      plare("train --dataset data --labels labels " + train_common + " --out run_dir --json");
  INFO(a.err);
  REQUIRE(a.code == 0);
  const auto b = plare("train --dataset mw.npz " + train_common + " --out run_npz --json");
  INFO(b.err);
  REQUIRE(b.code == 0);
  CHECK(last_json_line(b.out)["pairs"] == 60);
  bool compared = false;
  for (const auto& e : fs::directory_iterator(d.path / "run_dir" / "checkpoint")) {
    if (e.path().extension() != ".npy") continue;
    CAPTURE(e.path().filename().string());
    CHECK(plare_cli_test::slurp_binary(e.path()) ==
          plare_cli_test::slurp_binary(d.path / "run_npz" / "checkpoint" / e.path().filename()));
    compared = true;
  }
  CHECK(compared);
  // the score key as labels: "label" holds one score per segment (1 for the preferred one)
  CHECK(plare("train --dataset mw.npz --label-key label " + train_common + " --out run_scores")
            .code == 0);
  const auto bad_key =
      plare("train --dataset mw.npz --label-key rl_sum " + train_common + " --out run_bad");
  CHECK(bad_key.code == 2);
  CHECK(bad_key.err.find("--label-key") != std::string::npos);
  CHECK(bad_key.err.find("vlm_label") != std::string::npos);  // what the file has
  const auto no_labels = plare("train --dataset data " + train_common + " --out run_none");
  CHECK(no_labels.code == 2);
  CHECK(no_labels.err.find("--labels") != std::string::npos);

  // labelling the file: an oracle works on its rewards; a VLM teacher is refused with the reason
  const auto oracle = plare(
      "label --dataset mw.npz --pairs 10 --segment-length 16 --seed 1 --teacher oracle --out l2 "
      "--quiet");
  INFO(oracle.err);
  CHECK(oracle.code == 0);
  const auto vlm = plare(
      "label --dataset mw.npz --pairs 10 --segment-length 16 --seed 1 --teacher gemini --out l3 "
      "--quiet");
  CHECK(vlm.code == 2);
  CHECK(vlm.err.find("MetaWorld simulator states") != std::string::npos);
  CHECK_FALSE(fs::exists(d.path / "l3" / "manifest.json"));

  // a broken file: the message names the archive
  std::ofstream(d.path / "broken.npz") << "not a zip";
  const auto broken = plare("info --dataset broken.npz");
  CHECK(broken.code == 1);
  CHECK(broken.err.find("broken.npz: not a zip archive") != std::string::npos);
}

TEST_CASE(
    "plare import d4rl / minari, oracle labels on the import, VLM refused, export to Minari") {
  if (!PLARE_CLI_HAS_HDF5) return;
  const std::string py = plare_formats_test::python_with("PLARE_H5PY_PYTHON");
  if (py.empty()) return;
  plare_formats_test::temp_dir d("fmtcli5");
  const in_dir plare{d.path};
  const char* fixture = R"(
import h5py, numpy as np, sys
rng = np.random.default_rng(0)
with h5py.File(sys.argv[1], 'w') as f:
    f['observations'] = rng.standard_normal((200, 4)).astype(np.float32)
    f['actions'] = rng.uniform(-1, 1, (200, 2)).astype(np.float32)
    f['rewards'] = rng.standard_normal(200).astype(np.float32)
    t = np.zeros(200, dtype=bool); t[49] = t[99] = True
    f['terminals'] = t
    to = np.zeros(200, dtype=bool); to[149] = True
    f['timeouts'] = to
)";
  REQUIRE(plare_formats_test::run_python(py, d.path, "fixture", fixture,
                                         (d.path / "d4rl.hdf5").string())
              .code == 0);
  const auto imp =
      plare("import --format d4rl --input d4rl.hdf5 --out imported --task walker --json");
  INFO(imp.err);
  REQUIRE(imp.code == 0);
  CHECK(last_json_line(imp.out)["episodes"] == 4);
  const auto oracle = plare(
      "label --dataset imported --pairs 20 --segment-length 10 --seed 1 --teacher oracle --out "
      "labels --quiet");
  INFO(oracle.err);
  CHECK(oracle.code == 0);
  const auto noisy = plare(
      "label --dataset imported --pairs 20 --segment-length 10 --seed 1 --teacher noisy --out "
      "noisy --quiet");
  INFO(noisy.err);
  CHECK(noisy.code == 0);
  const auto vlm = plare(
      "label --dataset imported --pairs 20 --segment-length 10 --seed 1 --teacher gemini --out l3 "
      "--quiet");
  CHECK(vlm.code == 2);
  CHECK(vlm.err.find("no simulator states") != std::string::npos);
  const auto ex = plare("export --format minari --dataset imported --out minari_out --json");
  INFO(ex.err);
  REQUIRE(ex.code == 0);
  const char* check = R"(
import h5py, json, sys
f = h5py.File(sys.argv[1] + '/data/main_data.hdf5', 'r')
print(len(f.keys()), f['episode_0/observations'].shape[0], json.load(open(sys.argv[1] + '/data/metadata.json'))['dataset_id'])
)";
  const auto c =
      plare_formats_test::run_python(py, d.path, "check", check, (d.path / "minari_out").string());
  INFO(c.out);
  CHECK(c.out.find("4 51 plare/walker-v0") != std::string::npos);
  const auto back = plare("import --format minari --input minari_out --out again --json");
  INFO(back.err);
  REQUIRE(back.code == 0);
  CHECK(last_json_line(back.out)["steps"] == 200);

  // the HDF5 file is read in a child process (libhdf5 1.10.8 can overflow its heap on a damaged
  // file, tests/fuzz/README.md finding 14): the child's errors are the program's, unchanged ...
  {
    std::ofstream(d.path / "garbage.hdf5") << "not an HDF5 file at all";
    const auto r = plare("import --format d4rl --input garbage.hdf5 --out g1 --json");
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find("garbage.hdf5") != std::string::npos, r.err);
    CHECK(last_json_line(r.out)["kind"] == "data");
    CHECK(last_json_line(r.out)["file"] == "garbage.hdf5");
    CHECK(!fs::exists(d.path / "g1" / "manifest.json"));
  }
#ifdef PLARE_TEST_HDF5_CRASH_PRELOAD
  // ... and a crash inside libhdf5 stops only the child: the file is named, nothing imported
  {
    const auto r = plare_cli_test::run_program(
        "cd " + d.path.string() + " && LD_PRELOAD=" + PLARE_TEST_HDF5_CRASH_PRELOAD + " " +
            PLARE_CLI_PATH,
        "import --format d4rl --input d4rl.hdf5 --out crashed --json");
    CHECK(r.code == 1);
    CHECK_MESSAGE(
        r.err.find("d4rl.hdf5: reading it crashed libhdf5 (signal 11") != std::string::npos, r.err);
    CHECK(last_json_line(r.out)["kind"] == "data");
    CHECK(!fs::exists(d.path / "crashed" / "manifest.json"));
    // the same command without the broken library imports the file
    const auto ok = plare("import --format d4rl --input d4rl.hdf5 --out crashed --json");
    CHECK_MESSAGE(ok.code == 0, ok.err);
  }
#endif
}

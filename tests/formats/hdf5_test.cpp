// SPDX-License-Identifier: MIT
// Minari and D4RL HDF5 (issue 21): h5py-written fixtures imported into plare's dataset, our
// Minari export read back by h5py bit for bit, and malformed files failing with errors that name
// the file and the dataset path.
#include <doctest/doctest.h>

#include <plare/hdf5/minari.hpp>
#include <plare/io/dataset_io.hpp>

#include "../learn/learn_test_util.hpp"
#include "formats_test_util.hpp"

namespace {
namespace fs = std::filesystem;
using plare_formats_test::run_python;
using plare_formats_test::temp_dir;

std::string h5py() { return plare_formats_test::python_with("PLARE_H5PY_PYTHON"); }

// a Minari 0.5 folder: 3 episodes of 4, 2 and 5 steps, obs 3, action 2; episode 1 has infos/success
const char* minari_fixture = R"(
import h5py, numpy as np, json, os, sys
root = sys.argv[1]; os.makedirs(root + '/data', exist_ok=True)
with h5py.File(root + '/data/main_data.hdf5', 'w') as f:
    for i, T in enumerate([4, 2, 5]):
        g = f.create_group('episode_%d' % i)
        g.attrs['id'] = i; g.attrs['total_steps'] = T; g.attrs['seed'] = 10 + i
        g['observations'] = (np.arange((T + 1) * 3).reshape(T + 1, 3) + 100 * i).astype(np.float32) / 8
        g['actions'] = (np.arange(T * 2).reshape(T, 2) - i).astype(np.float32) / 4
        g['rewards'] = np.arange(T, dtype=np.float64) + i
        g['terminations'] = np.array([False] * (T - 1) + [True])
        g['truncations'] = np.zeros(T, dtype=bool)
        inf = g.create_group('infos')
        if i == 1: inf['success'] = np.array([False, True])
json.dump({'dataset_id': 'test/cube-v1', 'total_episodes': 3, 'total_steps': 11, 'data_format': 'hdf5',
           'minari_version': '0.5.3'}, open(root + '/data/metadata.json', 'w'))
)";

// D4RL: 10 steps, episodes end at terminal 3, timeout 6, and the file's end
const char* d4rl_fixture = R"(
import h5py, numpy as np, sys
with h5py.File(sys.argv[1], 'w') as f:
    f['observations'] = np.arange(30, dtype=np.float32).reshape(10, 3)
    f['actions'] = np.arange(20, dtype=np.float32).reshape(10, 2) / 10
    f['rewards'] = np.arange(10, dtype=np.float32)
    f['terminals'] = np.array([0, 0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=bool)
    f['timeouts'] = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0], dtype=bool)
    f['next_observations'] = np.arange(3, 33, dtype=np.float32).reshape(10, 3)
)";

std::string error_of(const fs::path& p, bool d4rl = false) {
  try {
    if (d4rl)
      plare::hdf5::read_d4rl<float>(p);
    else
      plare::hdf5::read_minari<float>(p);
  } catch (const plare::data_error& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE(
    "a Minari dataset written by h5py imports with its episodes, and exports back bit for bit") {
  const std::string py = h5py();
  if (py.empty()) {
    MESSAGE("python3-h5py not found: skipped");
    return;
  }
  temp_dir d("minari");
  const fs::path src = d.path / "src";
  const auto r = run_python(py, d.path, "fixture", minari_fixture, src.string());
  INFO(r.out);
  REQUIRE(r.code == 0);
  const auto ds = plare::hdf5::read_minari<float>(src);
  CHECK(ds.episode_count() == 3);
  CHECK(ds.step_count() == 11);
  CHECK(ds.episode(1).length == 2);
  CHECK(ds.observation_dim() == 3);
  CHECK(ds.action_dim() == 2);
  CHECK(ds.task == "test/cube-v1");
  CHECK_FALSE(ds.has_states());
  // episode 2, step 3: observations[3] = (9 + j + 200) / 8; its next observation is row 4
  CHECK(ds.observations()(1, 6 + 3) == (9 + 1 + 200) / 8.0f);
  CHECK(ds.extras().at("next_observations")(1, 6 + 3) == (12 + 1 + 200) / 8.0f);
  CHECK(ds.actions()(0, 4 + 1) == (2 - 1) / 4.0f);
  CHECK(ds.rewards()(0, 6 + 4) == 4 + 2);
  CHECK(ds.episode_succeeded(1));
  CHECK_FALSE(ds.episode_succeeded(0));
  CHECK(ds.generator_json.find("\"renderable\":false") != std::string::npos);
  // also through the data folder and the file itself
  CHECK(plare::hdf5::read_minari<float>(src / "data").step_count() == 11);
  CHECK(plare::hdf5::read_minari<float>(src / "data" / "main_data.hdf5").step_count() == 11);

  // export: the same values (float32), the (T+1)-th observation back from next_observations
  const fs::path out = d.path / "out";
  CHECK(plare::hdf5::write_minari(out, ds, "plare/cube-v0") ==
        plare::hdf5::final_observation::next_observations);
  const char* check = R"(
import h5py, numpy as np, json, sys
a, b = sys.argv[1], sys.argv[2]
fa = h5py.File(a + '/data/main_data.hdf5', 'r'); fb = h5py.File(b + '/data/main_data.hdf5', 'r')
assert sorted(fb.keys()) == ['episode_0', 'episode_1', 'episode_2'], list(fb.keys())
for k in fb.keys():
    ga, gb = fa[k], fb[k]
    assert gb.attrs['id'] == ga.attrs['id'] and gb.attrs['total_steps'] == ga.attrs['total_steps']
    for n in ['observations', 'actions']:
        assert gb[n].dtype == np.float32, (k, n, gb[n].dtype)
        assert gb[n].shape == ga[n].shape, (k, n)
        assert gb[n][()].tobytes() == ga[n][()].tobytes(), (k, n)
    assert (gb['rewards'][()] == ga['rewards'][()]).all()
    assert gb['terminations'].dtype == np.bool_ and gb['truncations'].dtype == np.bool_
    assert gb['truncations'][-1] and not gb['terminations'][()].any()
    assert gb['infos/success'].dtype == np.bool_
assert list(fb['episode_1/infos/success'][()]) == [False, True]
m = json.load(open(b + '/data/metadata.json'))
assert m['dataset_id'] == 'plare/cube-v0' and m['total_episodes'] == 3 and m['total_steps'] == 11 and m['data_format'] == 'hdf5'
assert json.loads(m['observation_space'])['shape'] == [3] and json.loads(m['action_space'])['shape'] == [2]
assert fb.attrs['total_steps'] == 11 and fb.attrs['dataset_id'] == 'plare/cube-v0'
print('ok')
)";
  const auto c = run_python(py, d.path, "check", check, src.string() + " " + out.string());
  INFO(c.out);
  CHECK(c.code == 0);
  CHECK(c.out.find("ok") != std::string::npos);
  // and back into plare: the same dataset
  const auto back = plare::hdf5::read_minari<float>(out);
  CHECK(back.observations() == ds.observations());
  CHECK(back.actions() == ds.actions());
  CHECK(back.rewards() == ds.rewards());
  CHECK(back.extras().at("next_observations") == ds.extras().at("next_observations"));
  CHECK(back.step_success() == ds.step_success());
  CHECK(back.episode_offsets() == ds.episode_offsets());
}

TEST_CASE("a plare dataset exported to Minari: h5py reads its episodes and the final observation") {
  const std::string py = h5py();
  if (py.empty()) return;
  temp_dir d("minariout");
  const auto ds = plare_test::point_mass_data<float>(3, 2);
  CHECK(plare::hdf5::write_minari(d.path / "m", ds, "plare/point-mass-v0") ==
        plare::hdf5::final_observation::repeated);
  const auto e = ds.episode(2);
  const char* check = R"(
import h5py, numpy as np, sys
f = h5py.File(sys.argv[1] + '/data/main_data.hdf5', 'r')
o = f['episode_2/observations']
print(o.shape[0], o.shape[1], f['episode_2'].attrs['total_steps'], '%.9g' % o[1, 0])
)";
  const auto c = run_python(py, d.path, "check", check, (d.path / "m").string());
  INFO(c.out);
  REQUIRE(c.code == 0);
  std::istringstream in(c.out);
  long rows = 0, cols = 0, steps = 0;
  double v = 0;
  in >> rows >> cols >> steps >> v;
  CHECK(rows == e.length + 1);
  CHECK(cols == ds.observation_dim());
  CHECK(steps == e.length);
  CHECK(static_cast<float>(v) == ds.observations()(0, e.begin + 1));
}

TEST_CASE("D4RL: one flat file split into episodes at terminals and timeouts") {
  const std::string py = h5py();
  if (py.empty()) return;
  temp_dir d("d4rl");
  const fs::path f = d.path / "hopper.hdf5";
  REQUIRE(run_python(py, d.path, "fixture", d4rl_fixture, f.string()).code == 0);
  const auto ds = plare::hdf5::read_d4rl<float>(f);
  CHECK(ds.episode_count() == 3);
  CHECK(ds.episode(0).length == 4);
  CHECK(ds.episode(1).length == 3);
  CHECK(ds.episode(2).length == 3);
  CHECK(ds.observations()(2, 5) == 17);
  CHECK(ds.actions()(1, 9) == 1.9f);
  CHECK(ds.extras().at("next_observations")(0, 9) == 30);
  // and it is a plare dataset like any other: saved and loaded
  plare::io::save_dataset(d.path / "ds", ds);
  CHECK(plare::io::load_dataset<float>(d.path / "ds").episode_offsets() == ds.episode_offsets());
}

TEST_CASE("malformed HDF5: errors name the file and the dataset path, nothing crashes") {
  const std::string py = h5py();
  if (py.empty()) return;
  temp_dir d("h5bad");
  const char* variants = R"(
import h5py, numpy as np, sys, os, shutil
out = sys.argv[1]
def ep(f, i, T, obs_rows=None, act=None):
    g = f.create_group('episode_%d' % i); g.attrs['id'] = i; g.attrs['total_steps'] = T
    g['observations'] = np.zeros((T + 1 if obs_rows is None else obs_rows, 3), dtype=np.float32)
    g['actions'] = np.zeros((T, 2), dtype=np.float32) if act is None else act
    g['rewards'] = np.zeros(T); g['terminations'] = np.zeros(T, dtype=bool); g['truncations'] = np.zeros(T, dtype=bool)
    return g
with h5py.File(out + '/no_actions.hdf5', 'w') as f:
    g = ep(f, 0, 3); del g['actions']
with h5py.File(out + '/short_obs.hdf5', 'w') as f:
    ep(f, 0, 3); ep(f, 1, 4, obs_rows=4)
with h5py.File(out + '/string_actions.hdf5', 'w') as f:
    ep(f, 0, 2, act=np.array([b'a', b'b']))
with h5py.File(out + '/dict_obs.hdf5', 'w') as f:
    g = ep(f, 0, 2); del g['observations']; o = g.create_group('observations'); o['pos'] = np.zeros((3, 2))
with h5py.File(out + '/no_episodes.hdf5', 'w') as f:
    f['x'] = np.zeros(3)
with h5py.File(out + '/d4rl_no_terminals.hdf5', 'w') as f:
    f['observations'] = np.zeros((5, 3)); f['actions'] = np.zeros((5, 2)); f['rewards'] = np.zeros(5)
with h5py.File(out + '/d4rl_rewards_2d.hdf5', 'w') as f:
    f['observations'] = np.zeros((5, 3)); f['actions'] = np.zeros((5, 2)); f['rewards'] = np.zeros((5, 2))
    f['terminals'] = np.zeros(5, dtype=bool)
with h5py.File(out + '/big.hdf5', 'w') as f:
    f['observations'] = np.random.rand(20000, 3); f['actions'] = np.zeros((20000, 2)); f['rewards'] = np.zeros(20000)
    f['terminals'] = np.zeros(20000, dtype=bool)
open(out + '/text.hdf5', 'w').write('observations,actions\n')
)";
  const auto r = run_python(py, d.path, "variants", variants, d.path.string());
  INFO(r.out);
  REQUIRE(r.code == 0);
  const auto at = [&](const std::string& n) { return d.path / n; };
  const auto has = [](const std::string& e, const std::string& part) {
    INFO(e);
    CHECK(e.find(part) != std::string::npos);
  };
  has(error_of(at("no_actions.hdf5")), "no_actions.hdf5: field '/episode_0/actions': missing");
  has(error_of(at("short_obs.hdf5")),
      "short_obs.hdf5: field '/episode_1/actions': has shape (4, 2), expected (3, dim)");
  has(error_of(at("string_actions.hdf5")),
      "string_actions.hdf5: field '/episode_0/actions': has string elements, expected float");
  has(error_of(at("dict_obs.hdf5")),
      "dict_obs.hdf5: field '/episode_0/observations': is a group, not a dataset");
  has(error_of(at("no_episodes.hdf5")), "no_episodes.hdf5: field '/': holds no episode_{i} groups");
  has(error_of(at("d4rl_no_terminals.hdf5"), true),
      "d4rl_no_terminals.hdf5: field '/terminals': missing");
  has(error_of(at("d4rl_rewards_2d.hdf5"), true),
      "d4rl_rewards_2d.hdf5: field '/rewards': has shape (5, 2), expected (5,)");
  has(error_of(at("text.hdf5")), "text.hdf5: not an HDF5 file");
  has(error_of(at("absent.hdf5")), "absent.hdf5: file is missing");
  fs::create_directories(d.path / "empty_folder");
  has(error_of(d.path / "empty_folder"),
      "empty_folder/data/main_data.hdf5: file is missing (not a Minari dataset folder)");
  {
    // a truncated file: its data are past the end
    const std::string bytes = plare_formats_test::slurp(at("big.hdf5"));
    std::ofstream(at("cut.hdf5"), std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
    const std::string e = error_of(at("cut.hdf5"), true);
    has(e, "cut.hdf5");
    CHECK(e != "no error");
  }
}

// issue 22: a dataset's extent is a number in the file. read() allocated it before reading (a
// 2 KB file declaring 2^36 never-written floats asked for 256 GB), and its element count was a
// wrapping product (a smaller buffer than the extent H5Dread then writes). An integer dataset's
// element size is checked before its buffer is sized.
TEST_CASE("fuzz regressions: a dataset declaring more values than the file stores is an error") {
  const std::string py = h5py();
  if (py.empty()) {
    MESSAGE("python3-h5py not found: skipped");
    return;
  }
  temp_dir d("h5extent");
  const char* script = R"(
import h5py, numpy as np, sys
with h5py.File(sys.argv[1] + '/unwritten.hdf5', 'w') as f:
    f.create_dataset('observations', shape=(2**34, 4), dtype='f4')
    f['actions'] = np.zeros((4, 2), dtype=np.float32); f['rewards'] = np.zeros(4)
    f['terminals'] = np.zeros(4, dtype=bool)
)";
  REQUIRE(run_python(py, d.path, "extent", script, d.path.string()).code == 0);
  const auto file = d.path / "unwritten.hdf5";
  CHECK(fs::file_size(file) < 10000);
  try {
    (void)plare::hdf5::read_d4rl<float>(file);
    FAIL("read 2^36 values from a small file");
  } catch (const plare::data_error& e) {
    CHECK(e.file() == file.string());
    CHECK(e.field() == "/observations");
    CHECK(e.reason() ==
          "declares 68719476736 elements (274877906944 bytes) but stores 0 bytes "
          "(damaged file?)");
  }
}

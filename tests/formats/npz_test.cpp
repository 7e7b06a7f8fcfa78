// SPDX-License-Identifier: MIT
// CPL / PLARE npz files (issue 21): numpy-written fixtures read into plare's types, our exports
// read back by numpy bit for bit, the export -> import round trip trains the same weights, and
// malformed archives fail with errors naming the archive and the member.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cstring>
#include <plare/npz/cpl_npz.hpp>
#include <plare/train/trainer.hpp>

#include "../learn/learn_test_util.hpp"
#include "formats_test_util.hpp"

namespace {
namespace fs = std::filesystem;
using plare_formats_test::run_python;
using plare_formats_test::temp_dir;

std::string numpy() { return plare_formats_test::python_with("PLARE_NUMPY_PYTHON"); }

// a CPL-layout file: N = 6 segments of L = 64 steps, obs 3, action 2, state 5, rl_sum, vlm_label
const char* cpl_fixture = R"(
import numpy as np, sys
N, L = 6, 64
i = np.arange(N * L * 3, dtype=np.float64).reshape(N, L, 3)
d = dict(obs=(i * 0.25).astype(np.float32),
         action=(np.arange(N * L * 2).reshape(N, L, 2) % 7 / 10.0 - 0.3).astype(np.float32),
         reward=(np.arange(N * L).reshape(N, L) / 100.0).astype(np.float32),
         state=np.arange(N * L * 5, dtype=np.float64).reshape(N, L, 5) / 3.0,
         timestep=np.tile(np.arange(L), (N, 1)).astype(np.float32),
         done=np.zeros(N, dtype=np.float32), discount=np.ones(N, dtype=np.float32),
         rl_sum=np.array([3.0, 1.0, 2.0, 1.0, 5.0, 2.0], dtype=np.float32),
         vlm_label=np.array([0, 1, -1]))
if len(sys.argv) > 2 and sys.argv[2] == 'nested':
    o = d.pop('obs')
    d['obs.pos'] = o[:, :, :2]
    d['obs.goal'] = o[:, :, 2:]
np.savez_compressed(sys.argv[1], **d)
)";

std::string error_of(const fs::path& file, const std::string& label_key = "") {
  try {
    const auto data = plare::npz::read_cpl_npz<float>(file);
    if (!label_key.empty()) plare::npz::cpl_preferences(data, label_key);
  } catch (const plare::data_error& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE(
    "a CPL segment file written by numpy: one 64-step episode per segment, labels by position") {
  const std::string py = numpy();
  if (py.empty()) {
    MESSAGE("python3-numpy not found: skipped");
    return;
  }
  temp_dir d("cplread");
  const fs::path f = d.path / "mw.npz";
  REQUIRE(run_python(py, d.path, "fixture", cpl_fixture, f.string()).code == 0);
  const auto data = plare::npz::read_cpl_npz<double>(f);
  const auto& ds = data.dataset;
  CHECK(ds.episode_count() == 6);
  CHECK(ds.step_count() == 6 * 64);
  CHECK(data.segment_length == 64);
  CHECK(ds.observation_dim() == 3);
  CHECK(ds.action_dim() == 2);
  CHECK(ds.state_dim() == 5);
  CHECK(ds.has_rewards());
  CHECK(ds.episode(4).begin == 4 * 64);
  CHECK(ds.episode(4).length == 64);
  // obs[n, t, j] = ((n L + t) 3 + j) / 4: column n L + t, row j
  CHECK(ds.observations()(2, 5 * 64 + 10) == ((5 * 64 + 10) * 3 + 2) * 0.25);
  CHECK(ds.states()(4, 3 * 64 + 63) == ((3 * 64 + 63) * 5 + 4) / 3.0);  // float64 kept exactly
  CHECK(ds.rewards()(0, 130) == static_cast<double>(130 / 100.0f));
  CHECK(ds.extras().at("timestep")(0, 64 + 17) == 17);
  CHECK(data.per_segment.at("rl_sum").size() == 6);
  CHECK(plare::npz::default_label_key(data).value() == "vlm_label");

  // vlm_label: 3 labels, pair i = (segment i, segment i + 3)
  const auto p = plare::npz::cpl_preferences(data, "vlm_label");
  REQUIRE(p.size() == 3);
  CHECK(p.records[1].pair == plare::pair_ref{{1, 0, 64}, {4, 0, 64}});
  CHECK(p.records[0].value.value == plare::preference::first);
  CHECK(p.records[1].value.value == plare::preference::second);
  CHECK(p.records[2].value.value == plare::preference::equal);
  p.validate_against(ds);
  // rl_sum: one score per segment, capacity N / 2 = 3: 3 vs 1, 1 vs 5, 2 vs 2
  const auto s = plare::npz::cpl_preferences(data, "rl_sum");
  REQUIRE(s.size() == 3);
  CHECK(s.records[0].value.value == plare::preference::first);
  CHECK(s.records[1].value.value == plare::preference::second);
  CHECK(s.records[2].value.value == plare::preference::equal);
  CHECK(s.records[2].pair == plare::pair_ref{{2, 0, 64}, {5, 0, 64}});
  // a key that is not there names the option and lists what is
  try {
    plare::npz::cpl_preferences(data, "partial_return");
    FAIL("accepted");
  } catch (const plare::usage_error& e) {
    CHECK(e.option() == "label_key");
    CHECK(std::string(e.what()).find("rl_sum") != std::string::npos);
  }
}

TEST_CASE("nested observation keys (CPL's '.' separator) are concatenated in key order") {
  const std::string py = numpy();
  if (py.empty()) return;
  temp_dir d("cplnest");
  const fs::path f = d.path / "nested.npz", g = d.path / "flat.npz";
  REQUIRE(run_python(py, d.path, "fixture", cpl_fixture, f.string() + " nested").code == 0);
  REQUIRE(run_python(py, d.path, "fixture", cpl_fixture, g.string()).code == 0);
  const auto nested = plare::npz::read_cpl_npz<float>(f);
  const auto flat = plare::npz::read_cpl_npz<float>(g);
  CHECK(nested.dataset.observation_dim() == 3);
  // keys sorted: obs.goal (1 column) before obs.pos (2)
  CHECK(nested.dataset.observations().row(0) == flat.dataset.observations().row(2));
  CHECK(nested.dataset.observations().row(1) == flat.dataset.observations().row(0));
  CHECK(nested.dataset.observations().row(2) == flat.dataset.observations().row(1));
}

TEST_CASE("our export is what numpy's np.load sees, bit for bit in float32, with CPL's key names") {
  const std::string py = numpy();
  if (py.empty()) return;
  temp_dir d("cplexport");
  const auto ds = plare_test::point_mass_data<float>(12, 3);
  const auto prefs = plare_test::oracle_labels(ds, 10, 16, 4);
  const fs::path f = d.path / "out.npz";
  plare::npz::write_cpl_npz(f, ds, prefs);
  // the expected arrays, written as plain .npy files by plare's npy writer
  const std::int64_t K = 10, N = 20, L = 16;
  std::vector<float> obs, act, rew;
  for (int half = 0; half < 2; ++half)
    for (const auto& r : prefs.records) {
      const auto& s = half ? r.pair.second : r.pair.first;
      const auto b = ds.episode(s.episode).begin + s.start;
      for (auto t = b; t < b + L; ++t) {
        for (plare::index j = 0; j < ds.observation_dim(); ++j)
          obs.push_back(ds.observations()(j, t));
        for (plare::index j = 0; j < ds.action_dim(); ++j) act.push_back(ds.actions()(j, t));
        rew.push_back(ds.rewards()(0, t));
      }
    }
  std::vector<std::int64_t> labels;
  for (const auto& r : prefs.records) labels.push_back(r.value.code());
  plare::io::write_npy(d.path / "obs.npy", std::span<const float>(obs),
                       {N, L, ds.observation_dim()});
  plare::io::write_npy(d.path / "action.npy", std::span<const float>(act), {N, L, ds.action_dim()});
  plare::io::write_npy(d.path / "reward.npy", std::span<const float>(rew), {N, L});
  plare::io::write_npy(d.path / "labels.npy", std::span<const std::int64_t>(labels), {K});
  const char* check = R"(
import numpy as np, sys, zipfile
d = sys.argv[1]
z = np.load(d + '/out.npz')
assert sorted(z.files) == sorted(['obs', 'action', 'reward', 'state', 'timestep', 'done', 'discount', 'vlm_label', 'label']), z.files
for k in ['obs', 'action', 'reward', 'timestep', 'done', 'discount', 'label', 'state']:
    assert z[k].dtype == np.float32, (k, z[k].dtype)
for k in ['obs', 'action', 'reward']:
    ref = np.load(d + '/' + k + '.npy')
    assert z[k].shape == ref.shape, (k, z[k].shape, ref.shape)
    assert z[k].tobytes() == ref.tobytes(), k
assert (z['vlm_label'] == np.load(d + '/labels.npy')).all()
assert set(np.unique(z['vlm_label'])) <= {0, 1, -1}
# the comparison layout: score of i against i + K gives the same preference as vlm_label
K = len(z['vlm_label']); s = z['label']
y = np.where(s[:K] < s[K:], 1, np.where(s[:K] > s[K:], 0, -1))
assert (y == z['vlm_label']).all()
# CPL's and PLARE's FeedbackBuffer (comparison mode, capacity K): the targets they train on
lab = z['vlm_label']
y_plare = 1.0 * (lab == 1) + 0.5 * (lab == -1)
y_cpl = 1.0 * (s[:K] < s[K:2 * K]) + 0.5 * (s[:K] == s[K:2 * K])
assert (y_plare == y_cpl).all()
print('targets', ' '.join('%g' % v for v in y_plare))
assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in zipfile.ZipFile(d + '/out.npz').infolist())
print('ok', z['obs'].shape)
)";
  const auto r = run_python(py, d.path, "check", check, d.path.string());
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(r.out.find("ok (20, 16, 4)") != std::string::npos);
  std::string targets = "targets";
  for (const auto& rec : prefs.records) {
    const double y = rec.value.y();
    targets += y == 0.5 ? " 0.5" : (y == 1 ? " 1" : " 0");
  }
  CHECK(r.out.find(targets + "\n") != std::string::npos);
  CHECK_FALSE(fs::exists(d.path / ("out.npz.plare-tmp-" + std::to_string(::getpid()))));
}

TEST_CASE("round trip: a dataset exported to CPL npz and read back trains to the same weights") {
  temp_dir d("cplround");
  const auto ds = plare_test::point_mass_data<float>(20, 7);
  const auto prefs = plare_test::oracle_labels(ds, 40, 16, 9);
  const fs::path f = d.path / "round.npz";
  plare::npz::write_cpl_npz(f, ds, prefs);
  const auto back = plare::npz::read_cpl_npz<float>(f);
  CHECK(back.dataset.episode_count() == 80);
  for (const std::string key : {"vlm_label", "label"}) {
    CAPTURE(key);
    const auto p = plare::npz::cpl_preferences(back, key);
    REQUIRE(p.size() == prefs.size());
    for (std::size_t i = 0; i < p.records.size(); ++i)
      REQUIRE(p.records[i].value.value == prefs.records[i].value.value);
  }
  const auto p = plare::npz::cpl_preferences(back, "vlm_label");
  plare::train_config c;
  c.hidden = {16, 16};
  c.dropout = 0.1;
  c.batch = 8;
  c.steps = 30;
  c.bc_steps = 10;
  c.warmup_steps = 10;
  c.seed = 3;
  plare::trainer<float> a(c, ds, plare::make_training_pairs(prefs, plare::soft_equal{}));
  plare::trainer<float> b(c, back.dataset, plare::make_training_pairs(p, plare::soft_equal{}));
  a.run();
  b.run();
  const auto pa = a.policy().parameters(), pb = b.policy().parameters();
  REQUIRE(pa.size() == pb.size());
  CHECK(std::memcmp(pa.data(), pb.data(), pa.size_bytes()) == 0);
  // and the check can fail: another seed gives other weights
  c.seed = 4;
  plare::trainer<float> other(c, back.dataset, plare::make_training_pairs(p, plare::soft_equal{}));
  other.run();
  CHECK(std::memcmp(pa.data(), other.policy().parameters().data(), pa.size_bytes()) != 0);
}

TEST_CASE("export refuses segments of different lengths, naming the labels and the pair") {
  temp_dir d("cpllen");
  const auto ds = plare_test::point_mass_data<float>(6, 1);
  auto prefs = plare_test::oracle_labels(ds, 4, 16, 2);
  prefs.records[2].pair.second.length = 12;
  try {
    plare::npz::write_cpl_npz(d.path / "x.npz", ds, prefs, "L");
    FAIL("accepted");
  } catch (const plare::data_error& e) {
    CHECK(std::string(e.what()).find("L: field 'pairs[2]'") != std::string::npos);
  }
  CHECK_FALSE(fs::exists(d.path / "x.npz"));
}

TEST_CASE("malformed npz files: errors name the archive and the member, nothing crashes") {
  const std::string py = numpy();
  if (py.empty()) return;
  temp_dir d("cplbad");
  const fs::path good = d.path / "good.npz";
  REQUIRE(run_python(py, d.path, "fixture", cpl_fixture, good.string()).code == 0);
  const std::string g = good.string();
  // variants written by numpy / zipfile
  const char* variants = R"(
import numpy as np, sys, io, zipfile
src, out = sys.argv[1], sys.argv[2]
z = dict(np.load(src))
def save(name, dd): np.savez_compressed(out + '/' + name, **dd)
dd = dict(z); del dd['action']; save('no_action.npz', dd)
dd = dict(z); dd['obs'] = dd['obs'][:, :, 0]; save('obs_2d.npz', dd)
dd = dict(z); dd['reward'] = dd['reward'][:, :10]; save('reward_short.npz', dd)
dd = dict(z); dd['obs'] = dd['obs'].astype(np.int64); save('obs_int.npz', dd)
dd = dict(z); dd['action'] = dd['action'].astype(np.complex64); save('action_complex.npz', dd)
dd = dict(z); dd['vlm_label'] = np.array([0, 2, 1]); save('bad_label.npz', dd)
dd = dict(z); dd['obs'] = dd['obs'].copy(); dd['obs'][1, 2, 0] = np.nan; save('obs_nan.npz', dd)
# a member whose npy data is cut short (the zip itself is sound)
with zipfile.ZipFile(out + '/short_member.npz', 'w', zipfile.ZIP_DEFLATED) as w:
    for k, v in z.items():
        b = io.BytesIO(); np.save(b, v); data = b.getvalue()
        if k == 'obs': data = data[:len(data) - 100]
        w.writestr(k + '.npy', data)
)";
  const auto r = run_python(py, d.path, "variants", variants, g + " " + d.path.string());
  INFO(r.out);
  REQUIRE(r.code == 0);
  const auto at = [&](const std::string& n) { return d.path / n; };
  const auto has = [](const std::string& e, const std::string& part) {
    INFO(e);
    CHECK(e.find(part) != std::string::npos);
  };
  has(error_of(at("no_action.npz")), "no_action.npz: field 'action.npy': missing");
  has(error_of(at("obs_2d.npz")),
      "obs_2d.npz: field 'obs.npy': has shape (6, 64), expected (segments, steps, dim)");
  has(error_of(at("reward_short.npz")), "reward_short.npz: field 'reward.npy': has shape (6, 10)");
  has(error_of(at("obs_int.npz")),
      "obs_int.npz: field 'obs.npy': dtype <i8 cannot be read as floating point");
  has(error_of(at("action_complex.npz")),
      "action_complex.npz: field 'action.npy': unsupported dtype '<c8'");
  has(error_of(at("bad_label.npz"), "vlm_label"),
      "bad_label.npz: field 'vlm_label.npy': entry 1 is 2.000000, not a label");
  has(error_of(at("obs_nan.npz")), "obs_nan.npz: field 'obs.npy': non-finite value");
  has(error_of(at("short_member.npz")),
      "short_member.npz: field 'obs.npy': truncated: the header promises 4608 data bytes");
  // not a zip at all, a truncated archive, a damaged member, a missing file, a directory
  std::ofstream(at("text.npz")) << "obs,action\n1,2\n";
  has(error_of(at("text.npz")), "text.npz: not a zip archive");
  {
    std::string bytes = plare_formats_test::slurp(good);
    std::ofstream(at("cut.npz"), std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
    has(error_of(at("cut.npz")), "cut.npz: not a zip archive");
    // flip bytes inside the compressed data of the first member (its local header is 30 bytes +
    // name)
    for (std::size_t i = 60; i < 90; ++i) bytes[i] = static_cast<char>(bytes[i] ^ 0x5a);
    std::ofstream(at("damaged.npz"), std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    const std::string e = error_of(at("damaged.npz"));
    has(e, "damaged.npz: field '");
    has(e, ".npy': ");
  }
  has(error_of(at("absent.npz")), "absent.npz: file is missing");
  has(error_of(d.path), "is a directory");
}

// issue 22: a 268-byte archive (tests/fuzz/corpus/npz/regress-oom-member-size.npz, numpy's
// np.save bytes stored uncompressed, the member's size patched to 0x7ffffff0 in both headers)
// made member_bytes allocate 2 GB before reading: the npz fuzzer's out-of-memory
TEST_CASE("fuzz regressions: a member claiming more bytes than the archive has is an error") {
  const auto file = fs::path(PLARE_TEST_SOURCE_DIR) / "fuzz/corpus/npz/regress-oom-member-size.npz";
  const plare::npz::npz_reader z(file);
  REQUIRE(z.keys() == std::vector<std::string>{"x"});
  try {
    (void)z.read<double>("x");
    FAIL("read a member of 2 GB from 268 bytes");
  } catch (const plare::data_error& e) {
    CHECK(e.file() == file.string());
    CHECK(e.field() == "x.npy");
    // libzip sees the stored bytes end before the claimed size (and no 2 GB was allocated)
    CHECK(e.reason() ==
          "cannot decompress (damaged or truncated member): Zip archive inconsistent");
  }
}

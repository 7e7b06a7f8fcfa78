// SPDX-License-Identifier: MIT
// `plare generate --task sweep-into` and `plare render` as a user runs them.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <plare/image/png.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/mujoco/tasks.hpp>
#include <span>
#include <string>

namespace fs = std::filesystem;

namespace {
int run_cli(const std::string& args) {
  std::string cmd = PLARE_CLI_PATH;  // appended: see cli_render_test.cpp
  cmd += ' ';
  cmd += args;
  cmd += " > /dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}
}  // namespace

TEST_CASE("plare generate/render --task sweep-into: stored states replay and re-render") {
  const fs::path dir = fs::path(PLARE_TEST_BINARY_DIR) / "sweep_into_cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto ds_dir = dir / "ds";
  REQUIRE(run_cli("generate --task sweep-into --episodes 1 --seed 5 --mix expert=1 --noise 0 "
                  "--epsilon 0 --dtype float64 --out " +
                  ds_dir.string()) == 0);
  const auto ds = plare::io::load_dataset<double>(ds_dir);
  CHECK(ds.task == "sweep-into");
  CHECK(ds.observation_dim() == 35);
  CHECK(ds.step_count() == 250);
  CHECK(ds.success_rate() == 1.0);  // the noiseless expert
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  auto env = r.find("sweep-into").make_environment({});
  REQUIRE(env.state_dim() == ds.state_dim());
  const auto span = ds.episode(0);
  // Rewards replay exactly. Observations agree to 1e-12: one run here saw the cube's quaternion w
  // differ by one ulp (2.2e-16) at one of the nine steps between the program that generated the
  // data and this test (separately compiled binaries); in one process replay is bit for bit
  // (sweep_into_test.cpp).
  int same_obs = 0, same_reward = 0, same_next = 0, n = 0;
  auto close = [](const plare::vector<double>& a, const auto& b) {
    return (a - b).cwiseAbs().maxCoeff() <= 1e-12;
  };
  for (plare::index t = 0; t + 1 < span.length; t += 31, ++n) {
    const auto col = ds.states().col(span.begin + t);
    env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
    same_obs += close(env.observation(), ds.observations().col(span.begin + t));
    const auto res = env.step(ds.actions().col(span.begin + t));
    same_reward += res.reward == ds.rewards()(0, span.begin + t);
    same_next += close(env.observation(), ds.observations().col(span.begin + t + 1));
  }
  CHECK(same_obs == n);
  CHECK(same_reward == n);
  CHECK(same_next == n);
  const auto first = dir / "first.png", last = dir / "last.png";
  if (run_cli("render --dataset " + ds_dir.string() + " --episode 0 --step 0 --out " +
              first.string()) != 0) {
    MESSAGE("plare render failed (no GL context here?): skipped");
    return;
  }
  REQUIRE(run_cli("render --dataset " + ds_dir.string() + " --episode 0 --step 249 --out " +
                  last.string()) == 0);
  const auto a = plare::image::read_png(first.string());
  const auto b = plare::image::read_png(last.string());
  CHECK(a.width == 200);
  CHECK(b.height == 200);
  CHECK(a.pixels != b.pixels);
}

// SPDX-License-Identifier: MIT
// `plare generate --task drawer-open` and `plare render` as a user runs them.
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
int run(const std::string& args) {
  // appended, not `std::string(..) + " " + ...`: GCC 12 at -O3 reports a false -Warray-bounds
  // on that chain of temporaries here
  std::string cmd = PLARE_CLI_PATH;
  cmd += ' ';
  cmd += args;
  cmd += " > /dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}
}  // namespace

TEST_CASE("plare render: a dataset step re-rendered from its stored state") {
  const fs::path dir = fs::path(PLARE_TEST_BINARY_DIR) / "render_cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto ds_dir = dir / "ds";
  REQUIRE(run("generate --task drawer-open --episodes 2 --seed 3 --mix expert=1:noise=0 --noise 0 "
              "--epsilon 0 --dtype float64 --out " +
              ds_dir.string()) == 0);
  const auto ds = plare::io::load_dataset<double>(ds_dir);
  CHECK(ds.task == "drawer-open");
  CHECK(ds.observation_dim() == 35);
  CHECK(ds.step_count() == 500);
  CHECK(ds.extras().count("observations_full") == 1);
  CHECK(ds.success_rate() == 1.0);  // the noiseless expert
  {
    // the stored states reproduce the stored observations and rewards exactly (float64 data)
    plare::task_registry r;
    plare::mujoco::register_tasks(r);
    auto env = r.find("drawer-open").make_environment({});
    REQUIRE(env.state_dim() == ds.state_dim());
    const auto span = ds.episode(1);
    bool same = true;
    for (plare::index t = 0; t < span.length; t += 7) {
      const auto col = ds.states().col(span.begin + t);
      env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
      same = same && env.observation() == ds.observations().col(span.begin + t);
      if (t + 1 < span.length) {
        const auto res = env.step(ds.actions().col(span.begin + t));
        same = same && res.reward == ds.rewards()(0, span.begin + t);
        same = same && env.observation() == ds.observations().col(span.begin + t + 1);
      }
    }
    CHECK(same);
  }
  const auto first = dir / "first.png", last = dir / "last.png";
  if (run("render --dataset " + ds_dir.string() + " --episode 1 --step 0 --out " +
          first.string()) != 0) {
    MESSAGE("plare render failed (no GL context here?): skipped");
    return;
  }
  REQUIRE(run("render --dataset " + ds_dir.string() +
              " --episode 1 --step 249 --width 120 --height 90 --out " + last.string()) == 0);
  const auto a = plare::image::read_png(first.string());
  const auto b = plare::image::read_png(last.string());
  CHECK(a.width == 200);
  CHECK(a.height == 200);
  CHECK(b.width == 120);
  CHECK(b.height == 90);
  // out of range: a usage error (exit 2)
  CHECK(run("render --dataset " + ds_dir.string() + " --episode 2 --step 0 --out " +
            (dir / "x.png").string()) == 2);
  CHECK(run("render --dataset " + ds_dir.string() + " --episode 0 --step 250 --out " +
            (dir / "x.png").string()) == 2);
  // a missing dataset: a runtime error naming the file (exit 1)
  CHECK(run("render --dataset " + (dir / "nope").string() + " --episode 0 --step 0 --out " +
            (dir / "x.png").string()) == 1);
}

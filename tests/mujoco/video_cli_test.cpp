// SPDX-License-Identifier: MIT
// `plare video` on drawer-open with a trained checkpoint, decoded by stb_image's GIF reader.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <plare/image/png.hpp>
#include <plare/mujoco/tasks.hpp>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {
struct video_result {
  int code;
  std::string out, err;
};
video_result video_run(const std::string& args, const fs::path& dir) {
  const auto o = dir / "out.txt", e = dir / "err.txt";
  std::string cmd = PLARE_CLI_PATH;  // appended: see cli_render_test.cpp
  cmd += ' ';
  cmd += args;
  cmd += " > " + o.string() + " 2> " + e.string();
  const int status = std::system(cmd.c_str());
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(o), slurp(e)};
}
nlohmann::json video_last_line(const std::string& out) {
  const auto end = out.find_last_not_of('\n');
  const auto start = out.rfind('\n', end);
  return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1));
}

struct decoded_gif {
  int w = 0, h = 0, frames = 0;
  std::vector<std::uint8_t> px;
  std::vector<int> delays;
  std::vector<std::uint8_t> frame(int f) const {
    const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3;
    return {px.begin() + static_cast<std::ptrdiff_t>(n * static_cast<std::size_t>(f)),
            px.begin() + static_cast<std::ptrdiff_t>(n * static_cast<std::size_t>(f + 1))};
  }
};
decoded_gif read_gif(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  decoded_gif g;
  int* delays = nullptr;
  int comp = 0;
  unsigned char* d = stbi_load_gif_from_memory(reinterpret_cast<const stbi_uc*>(bytes.data()),
                                               static_cast<int>(bytes.size()), &delays, &g.w, &g.h,
                                               &g.frames, &comp, 3);
  REQUIRE_MESSAGE(d != nullptr, p.string(), ": ", stbi_failure_reason());
  g.px.assign(d, d + static_cast<std::size_t>(g.w) * static_cast<std::size_t>(g.h) * 3 *
                         static_cast<std::size_t>(g.frames));
  g.delays.assign(delays, delays + g.frames);
  stbi_image_free(d);
  std::free(delays);
  return g;
}
}  // namespace

TEST_CASE("plare video: a checkpoint on drawer-open, an episode's worth of frames that differ") {
  const fs::path dir = fs::path(PLARE_TEST_BINARY_DIR) / "video_cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string ds = (dir / "ds").string(), labels = (dir / "labels").string(),
                    trained = (dir / "run").string();
  REQUIRE(video_run("generate --task drawer-open --episodes 2 --seed 3 --out " + ds, dir).code ==
          0);
  REQUIRE(
      video_run(
          "label --dataset " + ds + " --pairs 20 --segment-length 10 --seed 1 --out " + labels, dir)
          .code == 0);
  REQUIRE(video_run(
              "train --dataset " + ds + " --labels " + labels +
                  " --algo bc --hidden 8,8 --steps 4 --batch 4 --eval-episodes 0 --quiet --seed 1 "
                  "--out " +
                  trained,
              dir)
              .code == 0);

  // two short episodes, a frame per step: 1 + 12 frames each
  const auto short_gif = dir / "short.gif";
  auto r = video_run("video --task drawer-open --policy " + trained +
                         " --episodes 2 --episode-length 12 --width 40 --height 32 --json --out " +
                         short_gif.string(),
                     dir);
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = video_last_line(r.out);
  CHECK(j["kind"] == "checkpoint");
  REQUIRE(j["episodes"].size() == 2);
  CHECK(j["episodes"][0]["steps"] == 12);
  CHECK(j["episodes"][1]["steps"] == 12);
  const auto g = read_gif(short_gif);
  CHECK(g.w == 40);
  CHECK(g.h == 32);
  REQUIRE(g.frames == 26);
  CHECK(j["frames"] == 26);
  // the arm moves: consecutive frames differ, and so do the two episodes' starts (other seeds)
  int moved = 0;
  for (int f = 0; f + 1 < 13; ++f) moved += g.frame(f) != g.frame(f + 1);
  CHECK(moved >= 10);
  CHECK(g.frame(0) != g.frame(13));
  CHECK(g.frame(0) != g.frame(12));
  // each episode ends on a longer frame (stb reports milliseconds)
  CHECK(g.delays[0] == 50);
  CHECK(g.delays[12] == 800);
  CHECK(g.delays[25] == 800);

  // the task's whole horizon, a frame every 25 steps: 1 + horizon / 25
  plare::task_registry reg;
  plare::mujoco::register_tasks(reg);
  const auto horizon = reg.find("drawer-open").make_environment({}).max_episode_steps();
  const auto long_gif = dir / "long.gif";
  r = video_run(
      "video --task drawer-open --policy expert --episodes 1 --every 25 --width 24 "
      "--height 24 --palette fixed --json --out " +
          long_gif.string(),
      dir);
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto lj = video_last_line(r.out);
  const auto steps = lj["episodes"][0]["steps"].get<long long>();
  CHECK(steps <= horizon);
  CHECK(read_gif(long_gif).frames == 1 + steps / 25);

  r = video_run("video --task drawer-open --policy nowhere --out " + (dir / "x.gif").string(), dir);
  CHECK(r.code == 2);
  CHECK(r.err.find("'nowhere' is neither a policy of task drawer-open") != std::string::npos);
  CHECK(!fs::exists(dir / "x.gif"));
  fs::remove_all(dir);
}

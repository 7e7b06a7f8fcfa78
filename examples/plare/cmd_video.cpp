// SPDX-License-Identifier: MIT
// `plare video`: an animated GIF of a policy acting on a task, so a person can watch it (the
// episodes `plare eval --seed S` scores, rendered through the task's offscreen renderer).
#ifdef PLARE_HAS_IMAGE
#include <filesystem>
#include <memory>
#include <plare/core/rng.hpp>
#include <plare/image/gif.hpp>
#include <plare/io/durable.hpp>
#include <plare/io/checkpoint.hpp>

#include "cli.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::video_cmd {

namespace fs = std::filesystem;

struct video_options {
  std::string task;
  std::string policy;
  long long episodes = 2;
  long long episode_length = 0;
  std::uint64_t seed = 0;
  std::string out;
  int width = 96;
  int height = 96;
  std::string camera;
  long long every = 1;  ///< a frame every K steps
  int delay_cs = 5;     ///< per frame, hundredths of a second
  int end_delay_cs = 80;
  std::string palette = "median-cut";
};

plare_cli::summary run(const video_options& o) {
  const auto& task = plare_cli::tasks().find(o.task);
  plare::task_options topt;
  topt.episode_length = o.episode_length;
  auto env = task.make_environment(topt);
  if (!env.renderable())
    throw plare::usage_error("--task", "task '" + o.task + "' does not render");

  // the policy: a scripted one of the task, or a checkpoint (as `plare eval` takes them)
  std::function<void(const plare::vector<double>&, plare::vector<double>&)> act;
  std::function<void()> begin = [] {};
  std::string kind;
  std::shared_ptr<plare::scripted_policy> scripted;
  std::shared_ptr<plare::mlp_policy<float>> net;
  if (task.policies.count(o.policy) != 0) {
    kind = "scripted";
    scripted = std::make_shared<plare::scripted_policy>(task.policies.at(o.policy)(env));
    act = [scripted](const plare::vector<double>& obs, plare::vector<double>& a) {
      scripted->act(obs, a);
    };
    begin = [scripted] { scripted->reset(); };
  } else {
    fs::path dir = o.policy;
    if (!fs::exists(dir / "manifest.json") && fs::exists(dir / "checkpoint" / "manifest.json"))
      dir /= "checkpoint";
    if (!fs::exists(dir)) {
      std::string known;
      for (const auto& [k, v] : task.policies) known += (known.empty() ? "" : ", ") + k;
      throw plare::usage_error("--policy", "'" + o.policy + "' is neither a policy of task " +
                                               o.task + " (" + known +
                                               ") nor a checkpoint directory");
    }
    kind = "checkpoint";
    net = std::make_shared<plare::mlp_policy<float>>(plare::io::load_policy<float>(dir));
    if (net->observation_dim() != env.observation_dim() || net->action_dim() != env.action_dim())
      throw plare::data_error((dir / "manifest.json").string(), "policy",
                              "observation/action dims " + std::to_string(net->observation_dim()) +
                                  "/" + std::to_string(net->action_dim()) + " do not match task " +
                                  o.task + "'s " + std::to_string(env.observation_dim()) + "/" +
                                  std::to_string(env.action_dim()));
    auto obs_m = std::make_shared<plare::matrix<float>>(env.observation_dim(), 1);
    auto act_m = std::make_shared<plare::matrix<float>>(env.action_dim(), 1);
    act = [net, obs_m, act_m](const plare::vector<double>& obs, plare::vector<double>& a) {
      obs_m->col(0) = obs.cast<float>();
      net->act(*obs_m, *act_m);
      a = act_m->col(0).cast<double>();
    };
  }

  std::vector<plare::image::gif_frame> frames;
  nlohmann::json episodes = nlohmann::json::array();
  plare::vector<double> a(env.action_dim());
  plare_cli::progress bar("video", o.episodes);
  for (long long e = 0; e < o.episodes; ++e) {
    // the seeding of plare eval: episode e of --seed S starts where eval's episode e does
    plare::rng g = plare::rng::stream(o.seed, static_cast<std::uint64_t>(e));
    begin();
    env.reset(g);
    const std::size_t first = frames.size();
    frames.push_back({env.render(o.width, o.height, o.camera), o.delay_cs});
    bool success = false;
    double ret = 0;
    plare::index steps = 0;
    for (plare::index t = 0; t < env.max_episode_steps(); ++t) {
      act(env.observation(), a);
      const auto s = env.step(a);
      ++steps;
      ret += s.reward;
      success = success || s.success;
      if (steps % o.every == 0)
        frames.push_back({env.render(o.width, o.height, o.camera), o.delay_cs});
      if (s.done) break;
    }
    frames.back().delay_cs = o.end_delay_cs;  // a pause between episodes
    episodes.push_back({{"steps", steps},
                        {"frames", frames.size() - first},
                        {"success", success},
                        {"return", ret}});
    bar.update(e + 1);
  }
  bar.finish();
  plare::image::gif_options gopt;
  gopt.palette = o.palette == "fixed" ? plare::image::gif_palette::fixed
                                      : plare::image::gif_palette::median_cut;
  const auto bytes =
      plare::image::encode_gif(std::span<const plare::image::gif_frame>(frames), gopt);
  plare::io::write_file_atomic(o.out, std::string(bytes.begin(), bytes.end()));
  plare_cli::say("wrote " + o.out + ": " + o.task + " / " + o.policy + ", " +
                 std::to_string(o.episodes) + " episodes, " + std::to_string(frames.size()) +
                 " frames of " + std::to_string(o.width) + "x" + std::to_string(o.height) + " (" +
                 std::to_string(bytes.size() / 1024) + " KiB)");
  return {{"command", "video"},      {"task", o.task},
          {"policy", o.policy},      {"kind", kind},
          {"seed", o.seed},          {"out", o.out},
          {"frames", frames.size()}, {"bytes", bytes.size()},
          {"width", o.width},        {"height", o.height},
          {"every", o.every},        {"palette", o.palette},
          {"episodes", episodes}};
}

plare_cli::registrar reg{
    {"video", "an animated GIF of a policy acting on a task (scripted or a checkpoint)",
     [](CLI::App& app) {
       auto o = std::make_shared<video_options>();
       app.add_option("--task", o->task, "task name (e.g. drawer-open)")->required();
       app.add_option("--policy", o->policy,
                      "a checkpoint directory (or a `plare train --out` directory), or a "
                      "scripted policy of the task (expert, ...)")
           ->required();
       app.add_option("--out", o->out, "output GIF file")->required();
       app.add_option("--episodes", o->episodes, "number of episodes")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--episode-length", o->episode_length, "0: the task's default horizon")
           ->check(CLI::NonNegativeNumber);
       app.add_option("--seed", o->seed, "episode seed (plare eval's)")->capture_default_str();
       app.add_option("--width", o->width, "frame width")
           ->check(CLI::Range(8, 1024))
           ->capture_default_str();
       app.add_option("--height", o->height, "frame height")
           ->check(CLI::Range(8, 1024))
           ->capture_default_str();
       app.add_option("--camera", o->camera, "camera name (empty: the task's default view)");
       app.add_option("--every", o->every, "a frame every K steps (smaller files)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--delay", o->delay_cs, "frame delay in hundredths of a second")
           ->check(CLI::Range(1, 65535))
           ->capture_default_str();
       app.add_option("--end-delay", o->end_delay_cs,
                      "delay of each episode's last frame, hundredths of a second")
           ->check(CLI::Range(1, 65535))
           ->capture_default_str();
       app.add_option("--palette", o->palette, "median-cut (adapted to the frames) or fixed")
           ->check(CLI::IsMember({"median-cut", "fixed"}))
           ->capture_default_str();
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::video_cmd
#endif

// SPDX-License-Identifier: MIT
// `plare render`: one frame of a stored dataset step, re-rendered from its simulator state
// (datasets never store images), written as PNG.
#ifdef PLARE_HAS_IMAGE
#include <plare/image/png.hpp>
#include <plare/io/dataset_io.hpp>
#include <span>

#include "cli.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::render_cmd {

struct render_options {
  std::string dataset;
  long long episode = 0;
  long long step = 0;
  std::string out;
  int width = 200;
  int height = 200;
  std::string camera;  ///< empty: the task's default view (Sawyer tasks: corner)
};

plare_cli::summary run(const render_options& o) {
  const auto ds = plare::io::load_dataset<double>(o.dataset);
  if (ds.task.empty())
    throw plare::data_error(o.dataset + "/manifest.json", "task",
                            "is empty: the dataset does not say which task made it");
  if (!ds.has_states())
    throw plare::data_error(o.dataset + "/manifest.json", "state_dim",
                            "is 0: the dataset has no simulator states to render from");
  if (o.episode < 0 || o.episode >= ds.episode_count())
    throw plare::usage_error("--episode", std::to_string(o.episode) +
                                              " is out of range: the dataset has " +
                                              std::to_string(ds.episode_count()) + " episodes");
  const auto span = ds.episode(o.episode);
  if (o.step < 0 || o.step >= span.length)
    throw plare::usage_error("--step", std::to_string(o.step) + " is out of range: episode " +
                                           std::to_string(o.episode) + " has " +
                                           std::to_string(span.length) + " steps");
  const auto& task = plare_cli::tasks().find(ds.task);
  auto env = task.make_environment({});
  if (!env.renderable())
    throw plare::usage_error("--dataset", "task '" + ds.task + "' does not render");
  if (!env.stateful() || env.state_dim() != ds.state_dim())
    throw plare::data_error(o.dataset + "/states.npy", "states",
                            "rows are " + std::to_string(ds.state_dim()) + ", task '" + ds.task +
                                "' saves " + std::to_string(env.state_dim()) +
                                " (made by another version of the task?)");
  const auto col = ds.states().col(span.begin + o.step);
  env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
  const auto img = env.render(o.width, o.height, o.camera);
  plare::image::write_png(o.out, img);
  plare_cli::say("wrote " + o.out + ": " + ds.task + " episode " + std::to_string(o.episode) +
                 " step " + std::to_string(o.step) + " (" + std::to_string(img.width) + "x" +
                 std::to_string(img.height) + ")");
  return {{"command", "render"},  {"task", ds.task},
          {"episode", o.episode}, {"step", o.step},
          {"width", img.width},   {"height", img.height},
          {"out", o.out},         {"camera", o.camera.empty() ? std::string("default") : o.camera}};
}

plare_cli::registrar reg{
    {"render", "render one dataset step from its stored simulator state to a PNG",
     [](CLI::App& app) {
       auto o = std::make_shared<render_options>();
       app.add_option("--dataset", o->dataset, "dataset directory")->required();
       app.add_option("--episode", o->episode, "episode index")->required();
       app.add_option("--step", o->step, "step within the episode")->required();
       app.add_option("--out", o->out, "output PNG file")->required();
       app.add_option("--width", o->width, "frame width (default 200)")->check(CLI::PositiveNumber);
       app.add_option("--height", o->height, "frame height (default 200)")
           ->check(CLI::PositiveNumber);
       app.add_option(
           "--camera", o->camera,
           "camera name (Sawyer tasks: corner, the default, or corner2, PLARE's VLM view)");
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::render_cmd
#endif

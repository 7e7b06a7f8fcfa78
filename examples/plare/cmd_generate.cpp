// SPDX-License-Identifier: MIT
// `plare generate`: behaviour data for a task, written in plare's dataset format.
#include <plare/env/behaviour.hpp>
#include <plare/env/generate.hpp>
#include <plare/io/dataset_io.hpp>

#include "cli.hpp"
#include "guards.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::generate_cmd {

struct generate_options {
  std::string task;
  long long episodes = 0;
  std::uint64_t seed = 0;
  std::string out;
  double noise = -1;    // < 0: the task's default
  double epsilon = -1;  // < 0: the task's default
  std::string mix;      // empty: the task's default
  long long episode_length = 0;
  std::string dtype = "float32";
  bool force = false;
};

plare_cli::summary run(const generate_options& o) {
  const auto& task = plare_cli::tasks().find(o.task);
  if (plare_cli::options().preflight) {  // plare run: the options checked, nothing written
    if (!o.mix.empty()) plare::parse_behaviour_mix(o.mix);
    return {};
  }
  plare::task_options topt;
  topt.episode_length = o.episode_length;
  auto env = task.make_environment(topt);
  // before any episode: the output free (or --force), locked, and the arrays fitting in memory
  const auto claimed = plare_cli::claim_output(o.out, "plare.trajectories", false, o.force);
  plare_cli::require_memory(
      static_cast<double>(o.episodes) * static_cast<double>(env.max_episode_steps()) *
          static_cast<double>(env.observation_dim() + env.state_dim() + 8) * 8.0 * 2.0,
      "--episodes",
      std::to_string(o.episodes) + " episodes of up to " + std::to_string(env.max_episode_steps()) +
          " steps");
  plare::behaviour_options b;
  b.episodes = o.episodes;
  b.noise = o.noise >= 0 ? o.noise : task.default_noise;
  b.epsilon = o.epsilon >= 0 ? o.epsilon : task.default_epsilon;
  b.components = o.mix.empty() ? task.default_components() : plare::parse_behaviour_mix(o.mix);
  plare::rng g(o.seed);
  plare_cli::progress bar("generate " + o.task, o.episodes);
  auto on_episode = [&](plare::index e) { bar.update(e + 1); };
  nlohmann::json gen = {{"task", o.task},
                        {"episodes", o.episodes},
                        {"seed", o.seed},
                        {"noise", b.noise},
                        {"epsilon", b.epsilon},
                        {"mix", plare::behaviour_mix_spec(b.components)},
                        {"episode_length", env.max_episode_steps()},
                        {"plare_version", PLARE_VERSION_STRING}};
  // the mixture as it turned out: episodes, success and distance from the expert per component
  auto stamp = [&](const plare::behaviour_stats& st) {
    nlohmann::json comps = nlohmann::json::array();
    for (const auto& c : st.components) {
      nlohmann::json j = {{"spec", c.spec},
                          {"share", c.share},
                          {"episodes", c.episodes},
                          {"success_rate", c.success_rate()}};
      if (st.has_reference) j["mean_abs_action_diff_from_expert"] = c.action_distance;
      comps.push_back(j);
    }
    gen["components"] = comps;
    if (st.has_reference) gen["mean_abs_action_diff_from_expert"] = st.action_distance;
  };
  nlohmann::json comps_out;
  // one body for both storage types: generate, stamp the settings, save
  auto generate_and_save = [&]<class Scalar>() {
    auto res = plare::generate_behaviour<Scalar>(task, env, b, g, on_episode);
    auto& ds = res.dataset;
    stamp(res.stats);
    comps_out = gen["components"];
    ds.generator_json = gen.dump();
    bar.finish();
    plare::io::save_dataset(o.out, ds);
    return std::pair{ds.success_rate(), ds.step_count()};
  };
  const auto [success, steps] = o.dtype == "float32" ? generate_and_save.operator()<float>()
                                                     : generate_and_save.operator()<double>();
  plare_cli::say("wrote " + o.out + ": " + std::to_string(o.episodes) + " episodes, " +
                 std::to_string(steps) + " steps, episode success " +
                 std::to_string(100.0 * success).substr(0, 5) + "%");
  for (const auto& c : comps_out)
    plare_cli::say(
        "  " + c["spec"].get<std::string>() + ": " +
        std::to_string(c["episodes"].get<long long>()) + " episodes, success " +
        std::to_string(100.0 * c["success_rate"].get<double>()).substr(0, 5) + "%" +
        (c.contains("mean_abs_action_diff_from_expert")
             ? ", mean |a - expert(s)| " +
                   std::to_string(c["mean_abs_action_diff_from_expert"].get<double>()).substr(0, 5)
             : std::string()));
  plare_cli::summary out = {{"command", "generate"}, {"task", o.task},
                            {"out", o.out},          {"episodes", o.episodes},
                            {"steps", steps},        {"success_rate", success},
                            {"mix", gen["mix"]},     {"components", comps_out}};
  if (gen.contains("mean_abs_action_diff_from_expert"))
    out["mean_abs_action_diff_from_expert"] = gen["mean_abs_action_diff_from_expert"];
  return out;
}

plare_cli::registrar reg{
    {"generate", "generate behaviour data for a task (scripted policies with action noise)",
     [](CLI::App& app) {
       auto o = std::make_shared<generate_options>();
       app.add_option("--task", o->task, "task name (" + plare_cli::tasks().names() + ")")
           ->required();
       app.add_option("--episodes", o->episodes, "number of episodes")
           ->required()
           ->check(CLI::PositiveNumber);
       app.add_option("--seed", o->seed, "random seed")->required();
       app.add_option("--out", o->out, "output dataset directory")->required();
       app.add_option("--noise", o->noise, "std of Gaussian action noise (default: the task's)")
           ->check(CLI::NonNegativeNumber);
       app.add_option("--epsilon", o->epsilon,
                      "probability of a random action per step (default: the task's)")
           ->check(CLI::Range(0.0, 1.0));
       app.add_option("--mix", o->mix,
                      "behaviour mixture: "
                      "policy[=weight][:noise=S][:eps=P][:stop=A..B][:dims=K][:obsI=LO..HI],... "
                      "e.g. expert=0.5,biased=0.5 (default: the task's)");
       app.add_option("--episode-length", o->episode_length,
                      "steps per episode (default: the task's)")
           ->check(CLI::PositiveNumber);
       app.add_flag("--force", o->force, "replace an existing --out (atomically)");
       app.add_option("--dtype", o->dtype, "observation/action storage type")
           ->check(CLI::IsMember({"float32", "float64"}))
           ->capture_default_str();
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::generate_cmd

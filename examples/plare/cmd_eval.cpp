// SPDX-License-Identifier: MIT
// `plare eval`: success rate of a policy (a scripted one, a uniform random one, or a trained
// checkpoint) over N seeded episodes of a task, dropout off.
#include <filesystem>
#include <memory>
#include <plare/eval/evaluate.hpp>
#include <plare/io/checkpoint.hpp>

#include "cli.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::eval_cmd {

namespace fs = std::filesystem;

struct eval_options {
  std::string task;
  std::string policy;
  long long episodes = 25;
  long long episode_length = 0;
  std::uint64_t seed = 0;
};

plare_cli::summary run(const eval_options& o) {
  const auto& task = plare_cli::tasks().find(o.task);
  plare::task_options topt;
  topt.episode_length = o.episode_length;
  auto env = task.make_environment(topt);
  plare::evaluation_result r;
  std::string kind;
  if (o.policy == "random") {
    kind = "random";
    auto g = std::make_shared<plare::rng>(plare::rng::stream(o.seed, 0xA11CE));
    plare::scripted_policy p{[g](plare::const_vector_ref<double>, plare::vector_ref<double> a) {
      for (plare::index i = 0; i < a.size(); ++i) a[i] = plare::uniform(*g, -1.0, 1.0);
    }};
    r = plare::evaluate_scripted(p, env, o.episodes, o.seed);
  } else if (task.policies.count(o.policy) != 0) {
    kind = "scripted";
    auto p = task.policies.at(o.policy)(env);
    r = plare::evaluate_scripted(p, env, o.episodes, o.seed);
  } else {
    // a checkpoint: the directory itself, or a `plare train --out` directory holding checkpoint/
    fs::path dir = o.policy;
    if (!fs::exists(dir / "manifest.json") && fs::exists(dir / "checkpoint" / "manifest.json"))
      dir /= "checkpoint";
    if (!fs::exists(dir)) {
      std::string known = "random";
      for (const auto& [k, v] : task.policies) known += ", " + k;
      throw plare::usage_error("--policy", "'" + o.policy + "' is neither a policy of task " +
                                               o.task + " (" + known +
                                               ") nor a checkpoint directory");
    }
    kind = "checkpoint";
    const auto p = plare::io::load_policy<float>(dir);
    r = plare::evaluate_policy_parallel(
        p, [&] { return task.make_environment(topt); }, o.episodes, o.seed);
  }
  plare_cli::say(o.task + " / " + o.policy + ": success rate " +
                 std::to_string(100.0 * r.success_rate).substr(0, 5) + "% over " +
                 std::to_string(o.episodes) + " episodes (mean return " +
                 std::to_string(r.mean_return).substr(0, 7) + ")");
  return {{"command", "eval"},
          {"task", o.task},
          {"policy", o.policy},
          {"kind", kind},
          {"episodes", o.episodes},
          {"seed", o.seed},
          {"success_rate", r.success_rate},
          {"mean_return", r.mean_return}};
}

plare_cli::registrar reg{
    {"eval", "success rate of a policy over seeded episodes of a task", [](CLI::App& app) {
       auto o = std::make_shared<eval_options>();
       app.add_option("--task", o->task, "task name (e.g. point-mass)")->required();
       app.add_option(
              "--policy", o->policy,
              "a scripted policy of the task (expert, biased), random, or a checkpoint directory")
           ->required();
       app.add_option("--episodes", o->episodes, "number of episodes")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--episode-length", o->episode_length, "0: the task's default horizon");
       app.add_option("--seed", o->seed, "random seed")->capture_default_str();
       return [o] { return run(*o); };
     }}};

}  // namespace plare_cli::eval_cmd

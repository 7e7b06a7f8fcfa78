// SPDX-License-Identifier: MIT
// Deploying a trained policy the way a robot controller would: load a checkpoint once, then act
// on the MuJoCo task at a fixed rate (10 Hz: the loop sleeps until each next tick), and report
// how long `act` took per action (p50, p90, p99, max), the number the control rate must cover.
//
//   deploy CHECKPOINT [--task drawer-open] [--hz 10] [--steps 100] [--seed 0]
//
// CHECKPOINT is a `plare train --out` directory or its checkpoint/ folder. Built against the
// installed package (find_package(plare COMPONENTS core io mujoco)), as a user's program is.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <plare/io.hpp>
#include <plare/mujoco.hpp>
#include <plare/plare.hpp>
#include <string>
#include <thread>
#include <vector>

namespace {

struct options {
  std::filesystem::path checkpoint;
  std::string task = "drawer-open";
  double hz = 10;
  long steps = 100;
  std::uint64_t seed = 0;
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr,
               "deploy: %s\nusage: deploy CHECKPOINT [--task NAME] [--hz RATE] [--steps N] "
               "[--seed S]\n",
               why.c_str());
  std::exit(2);
}

options parse(int argc, char** argv) {
  options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--task")
        o.task = value();
      else if (a == "--hz")
        o.hz = std::stod(value());
      else if (a == "--steps")
        o.steps = std::stol(value());
      else if (a == "--seed")
        o.seed = std::stoull(value());
      else if (!a.empty() && a[0] == '-')
        usage("unknown option " + a);
      else
        o.checkpoint = a;
    } catch (const std::logic_error&) {
      usage(a + ": '" + argv[i] + "' is not a number");
    }
  }
  if (o.checkpoint.empty()) usage("no CHECKPOINT given");
  if (!(o.hz > 0 && o.hz <= 10000)) usage("--hz must be in (0, 10000]");
  if (o.steps <= 0) usage("--steps must be positive");
  return o;
}

/// Nearest-rank percentile of sorted values.
double percentile(const std::vector<double>& sorted, double p) {
  const auto rank =
      static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size(), std::max<std::size_t>(rank, 1)) - 1];
}

}  // namespace

int main(int argc, char** argv) try {
  const options o = parse(argc, argv);
  auto dir = o.checkpoint;
  if (!std::filesystem::exists(dir / "manifest.json") &&
      std::filesystem::exists(dir / "checkpoint" / "manifest.json"))
    dir /= "checkpoint";
  const auto policy = plare::io::load_policy<float>(dir);  // evaluation mode: dropout off

  plare::task_registry tasks;
  plare::mujoco::register_tasks(tasks);
  auto env = tasks.find(o.task).make_environment({});
  if (policy.observation_dim() != env.observation_dim() || policy.action_dim() != env.action_dim())
    throw plare::data_error((dir / "manifest.json").string(), "policy",
                            "dims " + std::to_string(policy.observation_dim()) + "/" +
                                std::to_string(policy.action_dim()) + " do not match task " +
                                o.task);

  // buffers allocated once: `act` itself allocates nothing (tests/perf checks that)
  plare::matrix<float> obs(env.observation_dim(), 1), act(env.action_dim(), 1);
  plare::vector<double> action(env.action_dim());
  std::vector<double> latency_us;
  latency_us.reserve(static_cast<std::size_t>(o.steps));
  plare::rng g = plare::rng::stream(o.seed, 0);
  env.reset(g);

  using clock = std::chrono::steady_clock;
  const auto period =
      std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / o.hz));
  auto next = clock::now();
  long missed = 0, episodes = 1, successes = 0;
  bool success = false;
  const auto start = clock::now();
  for (long i = 0; i < o.steps; ++i) {
    obs.col(0) = env.observation().cast<float>();
    const auto t0 = clock::now();
    policy.act(obs, act);
    const auto t1 = clock::now();
    latency_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    action = act.col(0).cast<double>();
    const auto s = env.step(action);
    success = success || s.success;
    if (s.done && i + 1 < o.steps) {
      successes += success ? 1 : 0;
      success = false;
      ++episodes;
      env.reset(g);
    }
    next += period;
    if (clock::now() > next) ++missed;  // this tick's work overran the period
    std::this_thread::sleep_until(next);
  }
  successes += success ? 1 : 0;
  const double wall = std::chrono::duration<double>(clock::now() - start).count();

  std::sort(latency_us.begin(), latency_us.end());
  std::printf("deploy: %s on %s, %ld actions at %.1f Hz in %.2f s (%ld ticks overran)\n",
              dir.string().c_str(), o.task.c_str(), o.steps, o.hz, wall, missed);
  std::printf("act latency over %zu actions: p50 %.1f us, p90 %.1f us, p99 %.1f us, max %.1f us\n",
              latency_us.size(), percentile(latency_us, 50), percentile(latency_us, 90),
              percentile(latency_us, 99), latency_us.back());
  std::printf("episodes %ld, with success %ld\n", episodes, successes);
  return 0;
} catch (const plare::error& e) {
  std::fprintf(stderr, "deploy: %s\n", e.what());
  return 1;
}

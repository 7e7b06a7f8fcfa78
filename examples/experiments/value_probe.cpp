// SPDX-License-Identifier: MIT
// value_probe DATASET [LENGTH] [STRIDE] [THREADS]: what the value-based oracle scores are made of,
// per behaviour component of a generated dataset (issue 14).
//
// `plare label --teacher oracle --score advantage` scores a segment with
//   A = sum_{t<L-1} gamma^t r_t + gamma^(L-1) V(s_last) - V(s_first),
// V(s) the discounted return of the task's scripted expert rolled out from the stored simulator
// state (plare/teacher/regret.hpp). When that score prefers a failing behaviour's segments to the
// expert's, the question is which term does it: the segment's own rewards, the value the expert
// recovers from where the segment ends, or the value it had where the segment began. This probe
// takes segments on a grid (every STRIDE steps of every episode, LENGTH long), values each
// segment's first and last state with the score's own `rollout_value` (discount 0.99, to the
// episode's end; with K > 0 the best of the expert's rollout and K noisy ones, SIGMA their
// action noise, as `--value-rollouts K --value-noise SIGMA`), and prints one CSV row per segment
// on stdout and, on stderr, per component: the mean of each term, how often the expert's own
// rollout succeeds from the first and the last state, and how often the behaviour's own episode
// succeeds.
//
// Built beside the plare program (target value_probe); reads a plare dataset directory with
// stored states and a behaviour mixture (behaviour.npy), as `plare generate` writes.
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <plare/env/point_mass.hpp>
#include <plare/io/dataset_io.hpp>
#include <plare/teacher/regret.hpp>
#include <plare/mujoco/tasks.hpp>
#include <string>
#include <thread>
#include <vector>

namespace {
struct rollout {
  double value = 0;      ///< discounted return of the expert from the state to the episode's end
  bool success = false;  ///< the expert reached the task's success rule on the way
};

struct row {
  plare::index episode = 0, start = 0;
  int component = 0;
  bool episode_success = false;
  double discounted = 0, partial_return = 0;
  rollout first, last;
  /// the score, sum_{t<L-1} gamma^t r_t + tail V(last) - V(first), with tail = gamma^(L-1)
  double advantage(double tail) const { return discounted + tail * last.value - first.value; }
};
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(
        stderr,
        "usage: value_probe DATASET [LENGTH=64] [STRIDE=31] [THREADS=2] [K=0] [SIGMA=0.3]\n");
    return 2;
  }
  const plare::index L = argc > 2 ? std::atol(argv[2]) : 64;
  const plare::index stride = argc > 3 ? std::atol(argv[3]) : 31;
  const unsigned threads = argc > 4 ? static_cast<unsigned>(std::atoi(argv[4])) : 2u;
  const int K = argc > 5 ? std::atoi(argv[5]) : 0;
  const double sigma = argc > 6 ? std::atof(argv[6]) : 0.3;
  const double gamma = 0.99;
  if (L < 2 || stride < 1 || threads < 1) {
    std::fprintf(stderr, "value_probe: LENGTH must be >= 2, STRIDE and THREADS >= 1\n");
    return 2;
  }
  try {
    const auto ds = plare::io::load_dataset<double>(argv[1]);
    if (!ds.has_states() || !ds.has_rewards())
      throw plare::usage_error("dataset", std::string(argv[1]) + " has no states or no rewards");
    const auto it = ds.extras().find("behaviour");
    if (it == ds.extras().end())
      throw plare::usage_error(
          "dataset", std::string(argv[1]) + " has no behaviour.npy (not a generated mixture)");
    const auto& behaviour = it->second;
    const auto gen = nlohmann::json::parse(ds.generator_json);
    std::vector<std::string> names;
    for (const auto& c : gen.at("components")) names.push_back(c.at("spec").get<std::string>());

    plare::task_registry tasks;
    plare::register_point_mass(tasks);
    plare::mujoco::register_tasks(tasks);
    const auto& task = tasks.find(ds.task);
    plare::task_options topt;
    if (gen.contains("episode_length"))
      topt.episode_length = gen["episode_length"].get<plare::index>();

    // V exactly as `plare label --score advantage --value-rollouts K --value-noise SIGMA` has it
    const plare::rollout_value<double> value(
        ds, [&] { return task.make_environment(topt); }, task.policies.at("expert"), gamma, K,
        sigma);
    std::vector<row> rows;
    for (plare::index e = 0; e < ds.episode_count(); ++e) {
      const auto ep = ds.episode(e);
      for (plare::index s = 0; s + L <= ep.length; s += stride) {
        row r;
        r.episode = e;
        r.start = s;
        r.component = static_cast<int>(behaviour(0, ep.begin + s));
        r.episode_success = ds.episode_succeeded(e);
        double w = 1;
        for (plare::index t = 0; t < L; ++t) {
          const double rew = ds.rewards()(0, ep.begin + s + t);
          r.partial_return += rew;
          if (t + 1 < L) r.discounted += w * rew, w *= gamma;
        }
        rows.push_back(r);
      }
    }

    std::atomic<std::size_t> next{0};
    std::mutex err_mutex;
    std::string err;
    auto work = [&] {
      try {
        auto env = task.make_environment(topt);
        auto expert = task.policies.at("expert")(env);
        plare::vector<double> action(env.action_dim());
        // whether the expert's own (deterministic) rollout reaches the success rule
        auto succeeds = [&](plare::index step) {
          const auto col = ds.states().col(step);
          env.restore_state(
              std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
          expert.reset();
          for (plare::index n = 0; n <= env.max_episode_steps(); ++n) {
            expert.act(env.observation(), action);
            const auto res = env.step(action);
            if (res.success) return true;
            if (res.done) break;
          }
          return false;
        };
        auto roll = [&](plare::index step) { return rollout{value.value(step), succeeds(step)}; };
        for (std::size_t i; (i = next.fetch_add(1)) < rows.size();) {
          auto& r = rows[i];
          const auto begin = ds.episode(r.episode).begin + r.start;
          r.first = roll(begin);
          r.last = roll(begin + L - 1);
        }
      } catch (const std::exception& ex) {
        std::lock_guard lock(err_mutex);
        err = ex.what();
        next.store(rows.size());
      }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (!err.empty()) throw std::runtime_error(err);
    const double tail = std::pow(gamma, static_cast<double>(L - 1));

    std::printf(
        "episode,start,component,episode_success,discounted_return,partial_return,"
        "v_first,v_last,expert_success_first,expert_success_last,advantage\n");
    for (const auto& r : rows)
      std::printf("%lld,%lld,%d,%d,%.6g,%.6g,%.6g,%.6g,%d,%d,%.6g\n",
                  static_cast<long long>(r.episode), static_cast<long long>(r.start), r.component,
                  r.episode_success ? 1 : 0, r.discounted, r.partial_return, r.first.value,
                  r.last.value, r.first.success ? 1 : 0, r.last.success ? 1 : 0, r.advantage(tail));

    // per component: the terms' means, over all its segments and by start step
    struct sums {
      double n = 0, g = 0, ret = 0, vf = 0, vl = 0, adv = 0, adv2 = 0, sf = 0, sl = 0, es = 0;
    };
    std::map<int, sums> all;
    std::map<std::pair<int, plare::index>, sums> by_start;
    auto add = [&](sums& s, const row& r) {
      s.n += 1, s.g += r.discounted, s.ret += r.partial_return, s.vf += r.first.value;
      const double a = r.advantage(tail);
      s.vl += tail * r.last.value, s.adv += a, s.adv2 += a * a;
      s.sf += r.first.success, s.sl += r.last.success, s.es += r.episode_success;
    };
    for (const auto& r : rows) add(all[r.component], r), add(by_start[{r.component, r.start}], r);
    auto print = [&](const std::string& what, const sums& s) {
      const double m = s.adv / s.n;
      std::fprintf(stderr,
                   "| %s | %.0f | %.1f | %.1f | %.1f | %.1f | %.1f +- %.1f | %.0f %% | %.0f %% | "
                   "%.0f %% |\n",
                   what.c_str(), s.n, s.ret / s.n, s.g / s.n, s.vf / s.n, s.vl / s.n, m,
                   std::sqrt(std::max(0.0, s.adv2 / s.n - m * m)), 100 * s.sf / s.n,
                   100 * s.sl / s.n, 100 * s.es / s.n);
    };
    std::fprintf(
        stderr,
        "| component | segments | partial return | discounted return | V(first) | "
        "gamma^(L-1) V(last) | advantage (mean +- std) | expert succeeds from first | "
        "from last | episode succeeds |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const auto& [c, s] : all)
      print(c < static_cast<int>(names.size()) ? names[static_cast<std::size_t>(c)]
                                               : std::to_string(c),
            s);
    // how often a segment of component c scores above one of the first component (the expert
    // in the shipped mixtures), and one of a failed episode above one of a successful episode,
    // over all such segment combinations: what a label on such a pair says, without noise
    auto above = [](const std::vector<double>& x, const std::vector<double>& y) {
      double n = 0;
      for (double a : x)
        for (double b : y) n += a > b;
      return x.empty() || y.empty() ? 0.0 : n / (static_cast<double>(x.size()) * y.size());
    };
    std::map<int, std::vector<double>> adv_by;
    std::vector<double> failed, succeeded;
    for (const auto& r : rows) {
      adv_by[r.component].push_back(r.advantage(tail));
      (r.episode_success ? succeeded : failed).push_back(r.advantage(tail));
    }
    std::fprintf(stderr, "\n");
    for (const auto& [c, a] : adv_by)
      if (c != adv_by.begin()->first)
        std::fprintf(stderr, "P(advantage of %s > of %s) = %.3f\n",
                     names.at(static_cast<std::size_t>(c)).c_str(),
                     names.at(static_cast<std::size_t>(adv_by.begin()->first)).c_str(),
                     above(a, adv_by.begin()->second));
    std::fprintf(stderr, "P(advantage of a failed episode's segment > a successful one's) = %.3f\n",
                 above(failed, succeeded));
    const auto st = value.stats();
    std::fprintf(stderr, "%lld rollouts of the value (%lld steps, %.1f s summed over threads)\n",
                 static_cast<long long>(st.rollouts), static_cast<long long>(st.steps), st.seconds);
    std::fprintf(stderr, "\nby start step:\n");
    for (const auto& [k, s] : by_start)
      print(std::to_string(k.first) + " @" + std::to_string(k.second), s);
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "value_probe: %s\n", ex.what());
    return 1;
  }
  return 0;
}

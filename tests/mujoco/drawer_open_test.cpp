// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <string>

#include <cmath>
#include <cstdlib>
#include <plare/env/generate.hpp>
#include <plare/mujoco/tasks.hpp>
#include <vector>

#include "test_helpers.hpp"

using plare::mujoco::drawer_open_env;

static_assert(plare::Environment<drawer_open_env>);
static_assert(plare::StatefulEnvironment<drawer_open_env>);
static_assert(plare::RenderableEnvironment<drawer_open_env>);

namespace {
// tasks.md 1.6, written out again here so the test does not trust the library's version
double tol(double x, double lo, double hi, double margin) {
  if (lo <= x && x <= hi) return 1.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  return 1.0 / (1.0 + 9.0 * d * d);
}
/// tasks.md 3.1's reward from the 39-dim observation and the TCP at reset.
double drawer_reward_by_hand(const plare::vector<double>& obs,
                             const std::array<double, 3>& init_tcp) {
  const double hx = obs[0], hy = obs[1], hz = obs[2];
  const double ox = obs[4], oy = obs[5], oz = obs[6];
  const double gx = obs[36], gy = obs[37], gz = obs[38];
  const double to_goal =
      std::sqrt((ox - gx) * (ox - gx) + (oy - gy) * (oy - gy) + (oz - gz) * (oz - gz));
  const double opening = tol(to_goal, 0, 0.02, 0.2);
  const double h0x = gx, h0y = gy + 0.2, h0z = gz;
  const double margin = std::sqrt(9 * (h0x - init_tcp[0]) * (h0x - init_tcp[0]) +
                                  9 * (h0y - init_tcp[1]) * (h0y - init_tcp[1]) +
                                  (h0z - init_tcp[2]) * (h0z - init_tcp[2]));
  const double reach =
      std::sqrt(9 * (ox - hx) * (ox - hx) + 9 * (oy - hy) * (oy - hy) + (oz - hz) * (oz - hz));
  return 5 * (tol(reach, 0, 0.01, margin) + opening);
}
void set_opening(drawer_open_env& env, double q) {
  env.data()->qpos[env.task().slide_qpos()] = q;
  env.data()->qvel[env.task().slide_dof()] = 0;
  env.refresh();
}
}  // namespace

TEST_CASE("drawer-open: observation layout, 35 = 39 without the previous hand and gripper") {
  drawer_open_env env;
  CHECK(env.observation_dim() == 35);
  CHECK(env.action_dim() == 4);
  CHECK(env.max_episode_steps() == 250);
  plare::rng g(11);
  const auto& obs = env.reset(g);
  const auto& full = env.full_observation();
  REQUIRE(obs.size() == 35);
  REQUIRE(full.size() == 39);
  for (int i = 0; i < 18; ++i) CHECK(obs[i] == full[i]);
  for (int i = 18; i < 35; ++i) CHECK(obs[i] == full[i + 4]);
  // prev = curr at reset
  for (int i = 0; i < 18; ++i) CHECK(full[18 + i] == full[i]);
  // object = drawer + (0, -0.16, 0) = (x0, 0.73, 0.09) closed, quaternion (1, 0, 0, 0) w first
  const double x0 = env.task().drawer_x();
  CHECK(full[4] == doctest::Approx(x0).epsilon(1e-9));
  CHECK(full[5] == doctest::Approx(0.73).epsilon(1e-9));
  CHECK(full[6] == doctest::Approx(0.09).epsilon(1e-9));
  CHECK(full[7] == doctest::Approx(1.0));
  for (int i = 8; i < 18; ++i) CHECK(full[i] == 0.0);
  CHECK(full[36] == x0);
  CHECK(full[37] == doctest::Approx(0.54));
  CHECK(full[38] == doctest::Approx(0.09));
  CHECK(full[3] == doctest::Approx(1.0));  // gripper open
  // after a step the previous block holds the reset frame
  Eigen::Vector4d a(1, 0, 0, -1);
  const plare::vector<double> before = full.head(18);
  env.step(a);
  for (int i = 0; i < 18; ++i) CHECK(env.full_observation()[18 + i] == before[i]);
  CHECK(env.full_observation()[0] > before[0] + 0.002);  // accelerating from rest towards +x
  CHECK_THROWS_AS(env.step(Eigen::Vector3d(0, 0, 0)), plare::config_error);
}

TEST_CASE("drawer-open: reset randomisation stays in range and follows the seed") {
  drawer_open_env env;
  plare::rng g(5);
  double lo = 1, hi = -1, hz_lo = 1, hz_hi = -1;
  for (int e = 0; e < 20; ++e) {
    const auto& o = env.reset(g);
    const double x0 = env.task().drawer_x();
    CHECK(x0 >= -0.1);
    CHECK(x0 < 0.1);
    lo = std::min(lo, x0), hi = std::max(hi, x0);
    CHECK(std::abs(env.task().opening(env.data())) < 2e-3);  // closed (a low hand may nudge it)
    CHECK(env.steps_taken() == 0);
    // hand: (0, 0.6, 0.2) + U(+-(0.25, 0.15, 0.2)), clipped to z >= 0.05; the weld lags a little
    CHECK(std::abs(o[0]) <= 0.25 + 0.01);
    CHECK(o[1] >= 0.45 - 0.01);
    CHECK(o[1] <= 0.75 + 0.01);
    CHECK(o[2] >= 0.05 - 0.01);
    CHECK(o[2] <= 0.40 + 0.01);
    hz_lo = std::min(hz_lo, o[2]), hz_hi = std::max(hz_hi, o[2]);
  }
  CHECK(hi - lo > 0.08);  // it does vary
  CHECK(hz_hi - hz_lo > 0.1);
  // same seed, same episode start, bit for bit
  drawer_open_env other;
  plare::rng g1(42), g2(42);
  CHECK(env.reset(g1) == other.reset(g2));
  // without hand randomisation the hand starts at (0, 0.6, 0.2)
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  drawer_open_env fixed(c);
  const auto& o = fixed.reset(g);
  CHECK(o[0] == doctest::Approx(0.0).epsilon(1e-3));
  CHECK(o[1] == doctest::Approx(0.6).epsilon(1e-3));
  CHECK(std::abs(o[2] - 0.2) < 2e-3);
  // the TCP is 4.5 cm below the hand
  CHECK(fixed.init_tcp()[2] == doctest::Approx(o[2] - 0.045).epsilon(1e-3));
}

TEST_CASE("drawer-open: success exactly at the stop, reward by tasks.md at constructed states") {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  drawer_open_env env(c);
  plare::rng g(3);
  env.reset(g);
  set_opening(env, -0.16);
  CHECK(env.evaluate().success);
  set_opening(env, -0.15);  // 1 cm short
  CHECK_FALSE(env.evaluate().success);
  set_opening(env, -0.165);  // a little past the stop (soft limit)
  CHECK(env.evaluate().success);

  // the reward at three states, against the formula computed here
  for (double q : {0.0, -0.08, -0.16}) {
    set_opening(env, q);
    const double want = drawer_reward_by_hand(env.full_observation(), env.init_tcp());
    CHECK(env.evaluate().reward == doctest::Approx(want).epsilon(1e-12));
  }
  // closed drawer, hand far: only a little caging reward; drawer at the stop: the opening term is 5
  set_opening(env, 0.0);
  const double closed = env.evaluate().reward;
  set_opening(env, -0.16);
  const double open = env.evaluate().reward;
  CHECK(closed < 2.0);
  CHECK(open > 5.0);
  CHECK(open <= 10.0);
  // the hand on the handle gives the full caging term: drive it there (drawer closed)
  set_opening(env, 0.0);
  const auto& o = env.full_observation();
  const std::array<double, 3> handle{o[4], o[5], o[6]};
  for (int t = 0; t < 60; ++t)
    plare_test::move_towards(env, {handle[0], handle[1], handle[2] + 0.2}, -1);
  for (int t = 0; t < 40; ++t) plare_test::move_towards(env, handle, -1, 10);
  const auto r = env.evaluate();
  const double want = drawer_reward_by_hand(env.full_observation(), env.init_tcp());
  CHECK(r.reward == doctest::Approx(want).epsilon(1e-12));
  CHECK(r.reward > 4.0);
  // the reward scale option scales it
  plare::mujoco::sawyer_config c10 = c;
  c10.reward_scale = 0.1;
  drawer_open_env scaled(c10);
  plare::rng g2(3);
  scaled.reset(g2);
  set_opening(scaled, -0.16);
  CHECK(scaled.evaluate().reward == doctest::Approx(0.1 * open).epsilon(1e-6));
}

TEST_CASE("drawer-open: the expert succeeds, random actions do not") {
  // 20 episodes each here for time; PLARE_MUJOCO_EPISODES=100 gives the figures
  const char* env_n = std::getenv("PLARE_MUJOCO_EPISODES");
  const int n = env_n ? std::max(1, std::atoi(env_n)) : 20;
  const double expert = plare_test::success_rate(true, n, 2024);
  const double random = plare_test::success_rate(false, n, 2024);
  MESSAGE("expert success " << expert << ", random " << random << " (" << n
                            << " episodes of 250 steps)");
  CHECK(expert >= 0.9);
  CHECK(random <= 0.1);
}

TEST_CASE(
    "drawer-open: save/restore replays a trajectory bit for bit, in the same and a fresh env") {
  drawer_open_env env;
  plare::rng g(9);
  env.reset(g);
  Eigen::Vector4d a;
  for (int t = 0; t < 60; ++t) {
    plare::mujoco::drawer_open_expert(env.observation(), a);
    env.step(a);
  }
  const auto s = env.save_state();
  CHECK(static_cast<plare::index>(s.size()) == env.state_dim());
  std::vector<Eigen::Vector4d> actions;
  std::vector<plare::vector<double>> obs;
  std::vector<double> rewards;
  plare::rng noise(1);
  for (int t = 0; t < 80; ++t) {
    plare::mujoco::drawer_open_expert(env.observation(), a);
    for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.5 * plare::normal(noise), -1.0, 1.0);
    actions.push_back(a);
    rewards.push_back(env.step(a).reward);
    obs.push_back(env.full_observation());
  }
  const auto end_state = env.save_state();
  CHECK(env.task().opening(env.data()) < -0.02);  // something happened

  auto replay = [&](drawer_open_env& e) {
    e.restore_state(s);
    CHECK(e.steps_taken() == 60);
    bool same = true;
    for (std::size_t t = 0; t < actions.size(); ++t) {
      const double r = e.step(actions[t]).reward;
      same = same && r == rewards[t] && e.full_observation() == obs[t];
    }
    CHECK(same);
    CHECK(e.save_state() == end_state);
  };
  replay(env);
  drawer_open_env fresh;  // a different drawer position until restored
  plare::rng g2(1234);
  fresh.reset(g2);
  replay(fresh);
  // a restored state reproduces its observation
  fresh.restore_state(s);
  env.restore_state(s);
  CHECK(fresh.observation() == env.observation());
  std::vector<double> short_state(s.begin(), s.end() - 1);
  CHECK_THROWS_AS(env.restore_state(short_state), plare::config_error);
}

TEST_CASE("drawer-open: the task registry builds it behind any_environment") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  const auto& t = r.find("drawer-open");
  CHECK(t.description == "open the drawer");
  CHECK(t.policies.count("expert") == 1);
  CHECK(t.policies.count("reach") == 1);
  plare::task_options o;
  o.episode_length = 100;
  auto env = t.make_environment(o);
  CHECK(env.max_episode_steps() == 100);
  CHECK(env.observation_dim() == 35);
  CHECK(env.stateful());
  CHECK(env.renderable());
  CHECK(env.has_full_observation());
  plare::rng g(1);
  env.reset(g);
  CHECK(env.full_observation().size() == 39);
  auto pol = t.policies.at("expert")(env);
  pol.reset();
  Eigen::Vector4d a;
  bool success = false, done = false;
  int steps = 0;
  while (!done) {
    pol.act(env.observation(), a);
    const auto res = env.step(a);
    success = success || res.success;
    done = res.done;
    ++steps;
  }
  CHECK(steps == 100);
  CHECK(success);
  CHECK(static_cast<plare::index>(env.save_state().size()) == env.state_dim());
}

TEST_CASE(
    "drawer-open: the default behaviour mixture succeeds about half the time, no component "
    "dominates") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  const auto& t = r.find("drawer-open");
  auto env = t.make_environment({});
  plare::behaviour_options opt;
  opt.components = t.default_components();
  opt.episodes = 40;  // 200 in the note (examples/docs/mujoco.md); 40 here, so the bounds are loose
  double total = 0;
  for (const auto& c : opt.components) total += c.weight;
  for (const auto& c : opt.components) {
    CHECK(c.weight / total <= 0.5);
    CHECK(c.noise >= 0);
  }
  plare::rng g(99);
  const auto res = plare::generate_behaviour(t, env, opt, g);
  MESSAGE("episode success of the default mixture: "
          << res.dataset.success_rate() << ", mean |a - expert(s)| " << res.stats.action_distance);
  CHECK(res.dataset.success_rate() >= 0.25);
  CHECK(res.dataset.success_rate() <= 0.75);
  CHECK(res.stats.action_distance > 0.1);
  for (const auto& c : res.stats.components) {
    MESSAGE(c.spec << ": " << c.episodes << " episodes, success " << c.success_rate()
                   << ", |a - expert| " << c.action_distance);
    if (c.spec.rfind("reach", 0) == 0 || c.spec.rfind("lift", 0) == 0) CHECK(c.successes == 0);
  }
}

TEST_CASE(
    "door-open / plate-slide / sweep-into: the default failure mixtures succeed about half the "
    "time") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  // 200 episodes in the note (examples/docs/mujoco.md: 44.0 %, 43.5 %); 30 here, loose bounds
  for (const char* name : {"door-open", "plate-slide", "sweep-into"}) {
    CAPTURE(name);
    const auto& t = r.find(name);
    auto env = t.make_environment({});
    plare::behaviour_options opt;
    opt.components = t.default_components();
    opt.episodes = 30;
    // five components; plate-slide's has no miscalibrated expert (tasks.hpp says why)
    REQUIRE(opt.components.size() == (std::string(name) == "plate-slide" ? 4u : 5u));
    double total = 0;
    for (const auto& c : opt.components) total += c.weight;
    for (const auto& c : opt.components) {
      CHECK(c.weight / total <= 0.5);
      CHECK(c.noise == 0.3);
      CHECK(t.policies.count(c.policy) == 1);
    }
    plare::rng g(7);
    const auto res = plare::generate_behaviour(t, env, opt, g);
    MESSAGE(std::string(name) << ": episode success " << res.dataset.success_rate()
                              << ", mean |a - expert(s)| " << res.stats.action_distance);
    CHECK(res.dataset.success_rate() >= 0.2);
    CHECK(res.dataset.success_rate() <= 0.8);
    CHECK(res.stats.action_distance > 0.1);
    for (const auto& c : res.stats.components)
      if (c.spec.rfind("expert", 0) != 0)
        CHECK(c.success_rate() <= 0.25);  // reach and the wrong way fail
  }
}

TEST_CASE(
    "drawer-open: the lift policy gets to the handle, pulls it up, and the drawer stays closed") {
  drawer_open_env env;
  plare::rng g(32);
  Eigen::Vector4d a;
  for (int e = 0; e < 3; ++e) {
    env.reset(g);
    bool success = false;
    int lifting = 0;
    for (int t = 0; t < 250; ++t) {
      plare::mujoco::drawer_open_lift(env.observation(), a);
      if (t > 150) lifting += a[2] > 0.5;
      success = env.step(a).success || success;
    }
    const auto& o = env.observation();
    CHECK_FALSE(success);
    CHECK(std::abs(env.task().opening(env.data())) < 0.01);
    CHECK(std::hypot(o[0] - o[4], o[1] - o[5]) < 0.06);  // at the handle
    CHECK(lifting > 10);                                 // and pulling up, the wrong way
  }
}

TEST_CASE("drawer-open: the reach policy gets to the handle and leaves the drawer closed") {
  drawer_open_env env;
  plare::rng g(31);
  Eigen::Vector4d a;
  for (int e = 0; e < 3; ++e) {
    env.reset(g);
    bool success = false;
    for (int t = 0; t < 250; ++t) {
      plare::mujoco::drawer_open_reach(env.observation(), a);
      success = env.step(a).success || success;
    }
    const auto& o = env.observation();
    CHECK_FALSE(success);
    CHECK(std::abs(env.task().opening(env.data())) < 0.01);
    CHECK(std::hypot(o[0] - o[4], o[1] - o[5]) < 0.03);  // it did reach the handle
  }
}

namespace {
/// drawer-open with the optional task hooks, counting their calls.
struct hooked_task : plare::mujoco::drawer_open_task {
  int resets = 0, steps = 0;
  double last_time = -1;
  void after_reset(mjModel*, mjData*) { ++resets; }
  void after_step(mjModel*, mjData* d) {
    ++steps;
    last_time = d->time;
  }
};
}  // namespace

TEST_CASE("sawyer base: the optional after_reset / after_step task hooks are called") {
  plare::mujoco::sawyer_env<hooked_task> env;
  static_assert(plare::StatefulEnvironment<plare::mujoco::sawyer_env<hooked_task>>);
  plare::rng g(1);
  env.reset(g);
  CHECK(env.task().resets == 1);
  CHECK(env.task().steps == 0);
  for (int t = 0; t < 3; ++t) env.step(Eigen::Vector4d(0, 0, 0, 0));
  CHECK(env.task().steps == 3);
  CHECK(env.task().last_time == env.data()->time);
}

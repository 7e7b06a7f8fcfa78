// SPDX-License-Identifier: MIT
// sweep-into (tasks.md 3.4): layout, randomisation, reward and success at constructed states,
// the expert and random bounds, dynamics (the cube rests on the top, drops into the hole),
// replay, the registry and the behaviour policies.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <plare/mujoco/tasks.hpp>
#include <string>
#include <utility>
#include <vector>

using plare::mujoco::sweep_into_env;

static_assert(plare::Environment<sweep_into_env>);
static_assert(plare::StatefulEnvironment<sweep_into_env>);
static_assert(plare::RenderableEnvironment<sweep_into_env>);

namespace {
// tasks.md 1.6, written out again here so the test does not trust the library's version
double tol(double x, double lo, double hi, double margin) {
  if (lo <= x && x <= hi) return 1.0;
  if (margin <= 0) return 0.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  return 1.0 / (1.0 + 9.0 * d * d);
}
double ham(double a, double b) {
  const double den = a + b - a * b;
  return den > 0 ? a * b / den : 0.0;
}

sweep_into_env fixed_env() {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  return sweep_into_env(c);
}

/// tasks.md 3.4's reward from the 39-dim observation, the TCP, the pad centres, the TCP at reset
/// and the cube's start; the pads' "initial" y are those of the open hand at the reset pose.
double sweep_reward_by_hand(const sweep_into_env& env) {
  const auto& obs = env.full_observation();
  const mjData* d = env.data();
  const double ox = obs[4], oy = obs[5], oz = obs[6];
  const auto tcp = env.tcp();
  const auto& it = env.init_tcp();
  const auto& o0 = env.task().cube_init();
  const double to_t = std::sqrt(ox * ox + (oy - 0.84) * (oy - 0.84));
  const double margin =
      std::sqrt(o0[0] * o0[0] + (o0[1] - 0.84) * (o0[1] - 0.84) + (o0[2] - oz) * (o0[2] - oz));
  const double in_place = tol(to_t, 0, 0.05, margin);
  const double pr = d->geom_xpos[3 * env.task().right_pad_geom() + 1];
  const double pl = d->geom_xpos[3 * env.task().left_pad_geom() + 1];
  const double dr = oy - pr, dl = pl - oy;
  const double mr = std::abs(std::abs(oy - (it[1] - 0.047)) - 0.05);
  const double ml = std::abs(std::abs(oy - (it[1] + 0.047)) - 0.05);
  const double y_cage = ham(tol(dr, 0.02, 0.05, mr), tol(dl, 0.02, 0.05, ml));
  const double y_grip = ham(tol(dr, 0.02, 0.025, mr), tol(dl, 0.02, 0.025, ml));
  const double xz = std::sqrt((tcp[0] - ox) * (tcp[0] - ox) + (tcp[2] - oz) * (tcp[2] - oz));
  const double xz_margin =
      std::sqrt((o0[0] - it[0]) * (o0[0] - it[0]) + (o0[2] - it[2]) * (o0[2] - it[2])) - 0.01;
  const double cage = ham(y_cage, tol(xz, 0, 0.01, xz_margin));
  const double grip = cage > 0.95 ? y_grip : 0.0;
  const double grasped = (cage + grip) / 2;
  return to_t < 0.05 ? 10.0 : 2 * grasped + 6 * ham(grasped, in_place);
}

/// Puts the cube at (x, y, z) at rest and refreshes positions and the observation.
void place_cube(sweep_into_env& env, double x, double y, double z) {
  mjData* d = env.data();
  const int q = env.task().cube_qpos(), v = env.task().cube_dof();
  d->qpos[q] = x, d->qpos[q + 1] = y, d->qpos[q + 2] = z;
  d->qpos[q + 3] = 1, d->qpos[q + 4] = d->qpos[q + 5] = d->qpos[q + 6] = 0;
  for (int i = 0; i < 6; ++i) d->qvel[v + i] = 0;
  env.refresh();
}

/// One P-controlled step of the hand towards `target` with gripper command `grip`.
plare::step_result move_towards(sweep_into_env& env, const std::array<double, 3>& target,
                                double grip, double gain = 25) {
  const auto h = env.hand_position();
  Eigen::Vector4d a;
  for (int i = 0; i < 3; ++i)
    a[i] = std::clamp(gain * (target[static_cast<std::size_t>(i)] - h[static_cast<std::size_t>(i)]),
                      -1.0, 1.0);
  a[3] = grip;
  return env.step(a);
}

bool in_hole(const plare::vector<double>& obs) {
  // the cube's top below the table top (5 mm allowance), its centre over the hole's floor
  return obs[6] < 0.035 && std::abs(obs[4]) < 0.08 && std::abs(obs[5] - 0.84) < 0.08;
}

using policy_fn = void (*)(plare::const_vector_ref<double>, plare::vector_ref<double>);

struct rollout_stats {
  double success = 0;  ///< episodes with success at any step
  double dropped = 0;  ///< episodes whose cube is in the hole within 20 steps of the first success
  double ended_in_hole = 0;
};
/// `episodes` seeded 250-step episodes of `policy` (nullptr: uniform random actions).
rollout_stats rollouts(policy_fn policy, int episodes, std::uint64_t seed) {
  sweep_into_env env;
  plare::rng g(seed);
  Eigen::Vector4d a;
  rollout_stats s;
  for (int e = 0; e < episodes; ++e) {
    env.reset(g);
    int first = -1, drop = -1;
    for (int t = 0; t < 250; ++t) {
      if (policy)
        policy(env.observation(), a);
      else
        for (int i = 0; i < 4; ++i) a[i] = plare::uniform(g, -1.0, 1.0);
      if (env.step(a).success && first < 0) first = t;
      if (first >= 0 && drop < 0 && in_hole(env.full_observation())) drop = t;
    }
    s.success += first >= 0;
    s.dropped += drop >= 0 && drop - first <= 20;
    s.ended_in_hole += in_hole(env.full_observation());
  }
  s.success /= episodes, s.dropped /= episodes, s.ended_in_hole /= episodes;
  return s;
}
int episode_count(int ci_default) {
  const char* n = std::getenv("PLARE_MUJOCO_EPISODES");
  return n ? std::max(1, std::atoi(n)) : ci_default;
}
}  // namespace

TEST_CASE("sweep-into: observation layout, cube, goal and the table with the hole") {
  auto env = fixed_env();
  CHECK(env.observation_dim() == 35);
  CHECK(env.action_dim() == 4);
  CHECK(env.max_episode_steps() == 250);
  plare::rng g(11);
  const auto& obs = env.reset(g);
  const auto& full = env.full_observation();
  REQUIRE(full.size() == 39);
  for (int i = 0; i < 18; ++i) CHECK(obs[i] == full[i]);
  for (int i = 18; i < 35; ++i) CHECK(obs[i] == full[i + 4]);
  for (int i = 0; i < 18; ++i) CHECK(full[18 + i] == full[i]);  // prev = curr at reset
  // the cube at its sampled start, resting on the 5 cm top: centre z = 0.05 + 0.02
  const auto& o0 = env.task().cube_init();
  CHECK(full[4] == doctest::Approx(o0[0]).epsilon(1e-6));
  CHECK(full[5] == doctest::Approx(o0[1]).epsilon(1e-6));
  CHECK(std::abs(full[6] - 0.07) < 1e-3);
  CHECK(std::abs(o0[2] - 0.07) < 1e-3);
  // quaternion x, y, z, w: the identity is (0, 0, 0, 1)
  CHECK(std::abs(full[7]) < 1e-6);
  CHECK(std::abs(full[8]) < 1e-6);
  CHECK(std::abs(full[9]) < 1e-6);
  CHECK(full[10] == doctest::Approx(1.0));
  for (int i = 11; i < 18; ++i) CHECK(full[i] == 0.0);
  CHECK(full[36] == 0.0);
  CHECK(full[37] == 0.84);
  CHECK(full[38] == 0.02);
  CHECK(full[3] == doctest::Approx(1.0));  // gripper open
  // the hole: 16 x 16 cm around (0, 0.84), floor z = 0; the top slab at z = 0.05 elsewhere
  const mjModel* m = env.model();
  auto ray_down = [&](double x, double y) {
    const mjtNum p[3] = {x, y, 0.5}, dir[3] = {0, 0, -1};
    int geom = -1;
    const mjtNum dist = mj_ray(m, env.data(), p, dir, nullptr, 1, -1, &geom);
    return 0.5 - dist;
  };
  const double pad_clear = 0.3;  // rays start far from the hand (x = 0.3 is outside it)
  CHECK(ray_down(0.0, 0.84) ==
        doctest::Approx(0.001).epsilon(1e-6));  // the dark floor plate (visual)
  CHECK(ray_down(0.075, 0.84) == doctest::Approx(0.001).epsilon(1e-6));    // still inside
  CHECK(ray_down(0.085, 0.84) == doctest::Approx(0.05).epsilon(1e-6));     // the slab beside it
  CHECK(ray_down(0.0, 0.925) == doctest::Approx(0.05).epsilon(1e-6));      // behind it
  CHECK(ray_down(pad_clear, 0.3) == doctest::Approx(0.05).epsilon(1e-6));  // the near table
  CHECK(m->body_mass[mj_name2id(m, mjOBJ_BODY, "plr_cube")] == doctest::Approx(0.01));
}

TEST_CASE(
    "sweep-into: reset randomisation stays in range, rejects starts near the hole, follows the "
    "seed") {
  sweep_into_env env;
  plare::rng g(5);
  double xlo = 1, xhi = -1, ylo = 1, yhi = -1;
  int resting = 0;
  const int n = 30;
  for (int e = 0; e < n; ++e) {
    env.reset(g);
    const auto& o0 = env.task().cube_init();
    CHECK(o0[0] >= -0.1);
    CHECK(o0[0] < 0.1);
    CHECK(o0[1] >= 0.6);
    CHECK(o0[1] < 0.7);
    CHECK(std::hypot(o0[0], o0[1] - 0.84) >= 0.15);
    xlo = std::min(xlo, o0[0]), xhi = std::max(xhi, o0[0]), ylo = std::min(ylo, o0[1]),
    yhi = std::max(yhi, o0[1]);
    // the randomised hand reset may nudge the cube (as in CPL's wrapper), mostly it does not
    const auto& o = env.full_observation();
    resting += std::hypot(o[4] - o0[0], o[5] - o0[1]) < 1e-3 && std::abs(o[6] - 0.07) < 1e-3;
  }
  CHECK(xhi - xlo > 0.1);
  CHECK(yhi - ylo > 0.05);
  CHECK(resting >= n * 3 / 4);
  sweep_into_env other;
  plare::rng g1(42), g2(42);
  CHECK(env.reset(g1) == other.reset(g2));
}

TEST_CASE("sweep-into: success within 0.05 of the hole centre horizontally; reward by tasks.md") {
  auto env = fixed_env();
  plare::rng g(3);
  env.reset(g);
  // 0.049 from the centre succeeds, 0.051 does not, whatever the height and the direction
  for (double z : {0.07, 0.02}) {
    place_cube(env, 0.049, 0.84, z);
    CHECK(env.evaluate().success);
    CHECK(env.evaluate().reward == 10.0);
    place_cube(env, 0.051, 0.84, z);
    CHECK_FALSE(env.evaluate().success);
    CHECK(env.evaluate().reward < 10.0);
    place_cube(env, 0.049 * std::cos(2.0), 0.84 + 0.049 * std::sin(2.0), z);
    CHECK(env.evaluate().success);
    place_cube(env, 0.051 * std::cos(2.0), 0.84 + 0.051 * std::sin(2.0), z);
    CHECK_FALSE(env.evaluate().success);
  }
  // the reward at constructed states (hand at the reset pose: caging small), against tasks.md
  for (const auto& p : std::vector<std::array<double, 3>>{{0.05, 0.65, 0.07},
                                                          {-0.02, 0.75, 0.07},
                                                          {0.051, 0.84, 0.03},
                                                          {0.2, 0.9, 0.07},
                                                          {0.0, 0.6, 0.07}}) {
    place_cube(env, p[0], p[1], p[2]);
    CAPTURE(p[0]);
    CAPTURE(p[1]);
    CHECK(env.evaluate().reward == doctest::Approx(sweep_reward_by_hand(env)).epsilon(1e-12));
    CHECK(env.evaluate().reward >= 0.0);
    CHECK(env.evaluate().reward < 10.0);
  }
  // the hand at the cube, open, straddling it: y caging 1, xz caging 1, so grasped >= 1/2
  place_cube(env, 0.0, 0.62, 0.07);
  const plare::vector<double> o = env.full_observation();
  const std::array<double, 3> over{o[4], o[5], o[6] + 0.2};
  for (int t = 0; t < 40; ++t) move_towards(env, over, -1);
  const std::array<double, 3> at{o[4], o[5], 0.115};  // the TCP level with the cube centre
  for (int t = 0; t < 40; ++t) move_towards(env, at, -1, 10);
  const double r = env.evaluate().reward;
  CHECK(r == doctest::Approx(sweep_reward_by_hand(env)).epsilon(1e-12));
  CHECK(r > 1.0);
  // far from the hole and from the hand: almost nothing
  place_cube(env, 0.4, 0.3, 0.07);
  CHECK(env.evaluate().reward < 0.5);
  // the reward scale option scales it
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  c.reward_scale = 0.1;
  sweep_into_env scaled(c);
  plare::rng g2(3);
  scaled.reset(g2);
  place_cube(scaled, 0.0, 0.84, 0.02);
  CHECK(scaled.evaluate().reward == doctest::Approx(1.0));
}

TEST_CASE("sweep-into: the expert succeeds and its cube drops into the hole; random actions fail") {
  // 20 episodes here for time; PLARE_MUJOCO_EPISODES=100 gives the figures
  const int n = episode_count(20);
  const auto expert = rollouts(&plare::mujoco::sweep_into_expert, n, 2024);
  const auto random = rollouts(nullptr, n, 2024);
  MESSAGE("expert success " << expert.success << " (cube in the hole within 20 steps "
                            << expert.dropped << ", at the end " << expert.ended_in_hole
                            << "), random " << random.success << " (" << n
                            << " episodes of 250 steps)");
  CHECK(expert.success >= 0.9);
  CHECK(expert.dropped >= 0.85);
  CHECK(random.success <= 0.1);
}

TEST_CASE(
    "sweep-into dynamics: the cube rests on the table top until it is pushed, then slides and "
    "drops") {
  auto env = fixed_env();
  plare::rng g(4);
  env.reset(g);
  const auto start = env.full_observation();
  // 40 steps with the hand still (mocap fixed, gripper open): the cube does not move or sink
  for (int t = 0; t < 40; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  const auto& o = env.full_observation();
  CHECK(std::abs(o[4] - start[4]) < 1e-4);
  CHECK(std::abs(o[5] - start[5]) < 1e-4);
  CHECK(std::abs(o[6] - 0.07) < 1e-3);
  const mjtNum* v = env.data()->qvel + env.task().cube_dof();
  CHECK(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) < 1e-3);
  // a cube placed 1 cm above the top falls onto it and comes to rest at z = 0.07
  place_cube(env, 0.05, 0.65, 0.08);
  for (int t = 0; t < 30; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  CHECK(std::abs(env.full_observation()[6] - 0.07) < 1e-3);
  CHECK(std::abs(env.full_observation()[4] - 0.05) < 1e-3);
  // placed over the hole it falls to the floor: centre z = 0.02
  place_cube(env, 0.0, 0.84, 0.07);
  for (int t = 0; t < 40; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  CHECK(std::abs(env.full_observation()[6] - 0.02) < 1e-3);
  CHECK(env.evaluate().success);
  // pushed by the far finger (behind the cube, the gripper open) towards +y the cube slides on
  // the top, then drops into the hole
  place_cube(env, 0.0, 0.62, 0.07);
  for (int t = 0; t < 40; ++t) move_towards(env, {0.0, 0.52, 0.2}, -1);
  for (int t = 0; t < 30; ++t) move_towards(env, {0.0, 0.52, 0.11}, -1, 10);
  CHECK(std::abs(env.full_observation()[5] - 0.62) < 2e-3);  // not touched yet
  int first = -1;
  for (int t = 0; t < 60; ++t) {
    move_towards(env, {0.0, 0.9, 0.11}, -1, 10);
    if (first < 0 && env.evaluate().success) first = t;
  }
  CHECK(first > 0);
  for (int t = 0; t < 30; ++t) move_towards(env, {0.0, 0.6, 0.25}, -1);  // the hand leaves
  CHECK(in_hole(env.full_observation()));
}

TEST_CASE(
    "sweep-into: save/restore replays a trajectory bit for bit, in the same and a fresh env") {
  sweep_into_env env;
  plare::rng g(9);
  env.reset(g);
  Eigen::Vector4d a;
  for (int t = 0; t < 30; ++t) {
    plare::mujoco::sweep_into_expert(env.observation(), a);
    env.step(a);
  }
  const auto s = env.save_state();
  CHECK(static_cast<plare::index>(s.size()) == env.state_dim());
  // 2 + qpos 16 + qvel 15 + ctrl 2 + mocap 7 + warm start 15 + previous frame 18 + o_init 3
  CHECK(env.state_dim() == 78);
  std::vector<Eigen::Vector4d> actions;
  std::vector<plare::vector<double>> obs;
  std::vector<double> rewards;
  plare::rng noise(1);
  for (int t = 0; t < 60; ++t) {
    plare::mujoco::sweep_into_expert(env.observation(), a);
    for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.3 * plare::normal(noise), -1.0, 1.0);
    actions.push_back(a);
    rewards.push_back(env.step(a).reward);
    obs.push_back(env.full_observation());
  }
  const auto end_state = env.save_state();
  auto replay = [&](sweep_into_env& e) {
    e.restore_state(s);
    bool same = true;
    for (std::size_t t = 0; t < actions.size(); ++t) {
      const double r = e.step(actions[t]).reward;
      same = same && r == rewards[t] && e.full_observation() == obs[t];
    }
    CHECK(same);
    CHECK(e.save_state() == end_state);
  };
  replay(env);
  sweep_into_env fresh;  // another cube start (and reward margin) until restored
  plare::rng g2(1234);
  fresh.reset(g2);
  replay(fresh);
  CHECK(fresh.task().cube_init() == env.task().cube_init());
}

TEST_CASE("sweep-into: the task registry builds it with its policies behind any_environment") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  REQUIRE(r.contains("sweep-into"));
  REQUIRE(r.contains("drawer-open"));
  const auto& t = r.find("sweep-into");
  CHECK(t.description == "sweep the red cube into the hole in the table");
  for (const char* p : {"expert", "reach", "beside", "short"}) CHECK(t.policies.count(p) == 1);
  plare::task_options o;
  o.episode_length = 120;
  auto env = t.make_environment(o);
  CHECK(env.max_episode_steps() == 120);
  CHECK(env.observation_dim() == 35);
  CHECK(env.stateful());
  CHECK(env.renderable());
  plare::rng g(1);
  env.reset(g);
  auto pol = t.policies.at("expert")(env);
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
  CHECK(steps == 120);
  CHECK(success);
}

TEST_CASE(
    "sweep-into: the failure policies go to the cube but (almost) never get it into the hole") {
  sweep_into_env env;
  Eigen::Vector4d a;
  // reach: leaves the cube where it is; beside: ends it beside the hole; short: in front of it
  const std::vector<std::pair<std::string, policy_fn>> policies{
      {"reach", &plare::mujoco::sweep_into_reach},
      {"beside", &plare::mujoco::sweep_into_beside},
      {"short", &plare::mujoco::sweep_into_short}};
  for (const auto& [name, f] : policies) {
    plare::rng g(31);
    int where = 0, successes = 0, near = 0;
    const int n = 5;
    for (int e = 0; e < n; ++e) {
      env.reset(g);
      const auto start = env.full_observation();
      bool success = false;
      double closest = 1;
      for (int t = 0; t < 250; ++t) {
        f(env.observation(), a);
        success = env.step(a).success || success;
        const auto& o = env.full_observation();
        closest = std::min(closest, std::hypot(o[0] - o[4], o[1] - o[5]));
      }
      const auto& o = env.full_observation();
      successes += success;
      near += closest < 0.04;
      if (name == "reach") where += std::hypot(o[4] - start[4], o[5] - start[5]) < 0.01;
      if (name == "beside")
        where += std::abs(o[4]) > 0.12 && o[5] > 0.7 && std::abs(o[6] - 0.07) < 2e-3;
      if (name == "short")
        where += std::abs(o[4]) < 0.06 && o[5] > 0.66 && std::abs(o[6] - 0.07) < 2e-3;
    }
    CAPTURE(name);
    CHECK(near == n);
    // a cube that slips out of the grip can be flung over the hole now and then (beside)
    CHECK(successes <= 1);
    CHECK(where >= n - 2);
  }
}

namespace {
/// Pixel (u, v) (v = 0 the top row) of world point p through the fixed camera `cam`.
std::array<double, 2> project(const sweep_into_env& env, int cam, const std::array<double, 3>& p,
                              int w, int h) {
  const mjData* d = env.data();
  const double* pos = d->cam_xpos + 3 * cam;
  const double* R = d->cam_xmat + 9 * cam;  // columns: camera x (right), y (up), z (backwards)
  const double rel[3] = {p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]};
  const double xc = rel[0] * R[0] + rel[1] * R[3] + rel[2] * R[6];
  const double yc = rel[0] * R[1] + rel[1] * R[4] + rel[2] * R[7];
  const double zc = rel[0] * R[2] + rel[1] * R[5] + rel[2] * R[8];
  const double f = 0.5 * h / std::tan(env.model()->cam_fovy[cam] * M_PI / 360.0);
  return {0.5 * w + f * xc / -zc, 0.5 * h - f * yc / -zc};
}
bool reddish(const plare::rgb_image& img, const std::array<double, 2>& uv) {
  const auto* px = img.at(static_cast<int>(uv[0]), static_cast<int>(uv[1]));
  return int(px[0]) > int(px[1]) + 60 && int(px[0]) > int(px[2]) + 60;
}
}  // namespace

TEST_CASE("sweep-into render: the cube on the table at the start, in the dark hole when solved") {
  auto env = fixed_env();
  plare::rng g(8);
  env.reset(g);
  const int W = 200, H = 200;
  plare::rgb_image start;
  try {
    start = env.render(W, H);
  } catch (const plare::error& e) {
    MESSAGE("rendering skipped: " << e.what());
    return;
  }
  const int cam = mj_name2id(env.model(), mjOBJ_CAMERA, "plr_corner");
  REQUIRE(cam >= 0);
  const plare::vector<double> o = env.full_observation();
  // the cube's top face centre is red where the camera projects it; the hole's floor is dark
  CHECK(reddish(start, project(env, cam, {o[4], o[5], o[6] + 0.02}, W, H)));
  const auto hole = project(env, cam, {0.0, 0.86, 0.001}, W, H);
  const auto* px = start.at(static_cast<int>(hole[0]), static_cast<int>(hole[1]));
  CHECK(int(px[0]) + int(px[1]) + int(px[2]) < 150);
  Eigen::Vector4d a;
  bool solved = false;
  for (int t = 0; t < 250 && !solved; ++t) {
    plare::mujoco::sweep_into_expert(env.observation(), a);
    solved = env.step(a).success;
  }
  REQUIRE(solved);
  for (int t = 0; t < 15; ++t) {  // let it drop
    plare::mujoco::sweep_into_expert(env.observation(), a);
    env.step(a);
  }
  const auto done = env.render(W, H);
  // the start position no longer shows the cube
  CHECK_FALSE(reddish(done, project(env, cam, {o[4], o[5], o[6] + 0.02}, W, H)));
  CHECK(done.pixels != start.pixels);
}

TEST_CASE("sweep-into: the VLM task description file matches the registry's") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  std::ifstream in(std::string(PLARE_TEST_SOURCE_DIR) + "/../examples/prompts/sweep-into.txt");
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);
  CHECK(line == r.find("sweep-into").description);
}

// SPDX-License-Identifier: MIT
// plate-slide (tasks.md 3.3): observation, the 3-D success rule and reward at constructed states,
// the expert against random actions, the plate's dynamics, replay, the behaviour policies.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <plare/mujoco/plate_slide.hpp>
#include <plare/mujoco/tasks.hpp>
#include <vector>

#include "task_episodes.hpp"

using plare::mujoco::plate_slide_env;
using plare_test::hamacher_by_hand;
using plare_test::tol_by_hand;

static_assert(plare::Environment<plate_slide_env>);
static_assert(plare::StatefulEnvironment<plate_slide_env>);
static_assert(plare::RenderableEnvironment<plate_slide_env>);

namespace {
plate_slide_env fixed_hand_env() {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  return plate_slide_env(c);
}
/// Puts the plate's centre at (x, y) (slides q = (x, y - 0.6)), at rest.
void set_plate(plate_slide_env& env, double x, double y) {
  auto* d = env.data();
  d->qpos[env.task().slide_qpos(0)] = x;
  d->qpos[env.task().slide_qpos(1)] = y - 0.6;
  d->qvel[env.task().slide_dof(0)] = 0;
  d->qvel[env.task().slide_dof(1)] = 0;
  env.refresh();
}
double norm(double x, double y, double z) { return std::sqrt(x * x + y * y + z * z); }
/// tasks.md 3.3's reward from the 39-dim observation, the TCP and the TCP at reset.
double plate_reward_by_hand(const plare::vector<double>& obs, const std::array<double, 3>& tcp,
                            const std::array<double, 3>& init_tcp) {
  const double ox = obs[4], oy = obs[5], oz = obs[6], gx = obs[36], gy = obs[37], gz = obs[38];
  const double to_goal = norm(ox - gx, oy - gy, oz - gz);
  if (to_goal < 0.05) return 10.0;
  const double in_place = tol_by_hand(to_goal, 0, 0.05, norm(0 - gx, 0.6 - gy, 0 - gz));
  const double reach = tol_by_hand(norm(tcp[0] - ox, tcp[1] - oy, tcp[2] - oz), 0, 0.05,
                                   norm(init_tcp[0], init_tcp[1] - 0.6, init_tcp[2]));
  return 8 * hamacher_by_hand(reach, in_place);
}
}  // namespace

TEST_CASE("plate-slide: observation layout, plate and goal by tasks.md 3.3") {
  plate_slide_env env;
  CHECK(env.observation_dim() == 35);
  CHECK(env.state_dim() == 2 + 11 + 11 + 0 + 2 + 7 + 11 + 18 + 2);
  plare::rng g(12);
  const auto& obs = env.reset(g);
  const auto& full = env.full_observation();
  for (int i = 0; i < 18; ++i) CHECK(obs[i] == full[i]);
  for (int i = 18; i < 35; ++i) CHECK(obs[i] == full[i + 4]);
  for (int i = 0; i < 18; ++i) CHECK(full[18 + i] == full[i]);
  // the plate at its start (0, 0.6, 0.015) (a low random hand may nudge it), quaternion (0, 0, 0,
  // 1)
  CHECK(std::abs(full[4]) < 0.01);
  CHECK(std::abs(full[5] - 0.6) < 0.01);
  CHECK(full[6] == doctest::Approx(0.015).epsilon(1e-9));
  CHECK(full[7] == 0.0);
  CHECK(full[8] == 0.0);
  CHECK(full[9] == 0.0);
  CHECK(full[10] == doctest::Approx(1.0));
  for (int i = 11; i < 18; ++i) CHECK(full[i] == 0.0);
  const auto goal = env.task().goal();
  CHECK(full[36] == goal[0]);
  CHECK(full[37] == goal[1]);
  CHECK(full[38] == 0.0);
  // the goal frame and its site are where the goal says
  const int frame = mj_name2id(env.model(), mjOBJ_BODY, "plr_goal_frame");
  const int site = mj_name2id(env.model(), mjOBJ_SITE, "plr_goal");
  for (int i = 0; i < 3; ++i) {
    CHECK(env.data()->xpos[3 * frame + i] == goal[static_cast<std::size_t>(i)]);
    CHECK(env.data()->site_xpos[3 * site + i] == goal[static_cast<std::size_t>(i)]);
  }
  // the plate moves on its slides only: x in [-0.2, 0.2], y in [0.6, 0.9], z fixed
  set_plate(env, 0.13, 0.81);
  CHECK(full[4] == doctest::Approx(0.13));
  CHECK(full[5] == doctest::Approx(0.81));
  CHECK(full[6] == doctest::Approx(0.015));
  const auto* m = env.model();
  const int jx = m->dof_jntid[env.task().slide_dof(0)], jy = m->dof_jntid[env.task().slide_dof(1)];
  CHECK(m->jnt_range[2 * jx] == -0.2);
  CHECK(m->jnt_range[2 * jx + 1] == 0.2);
  CHECK(m->jnt_range[2 * jy] == 0.0);
  CHECK(m->jnt_range[2 * jy + 1] == doctest::Approx(0.3));
  CHECK(m->dof_damping[env.task().slide_dof(0)] == 1.0);
  CHECK(m->body_mass[m->jnt_bodyid[jx]] == doctest::Approx(0.05));
}

TEST_CASE("plate-slide: reset randomisation g_x in [-0.1, 0.1], g_y in [0.85, 0.9], seeded") {
  plate_slide_env env;
  plare::rng g(6);
  double xlo = 1, xhi = -1, ylo = 2, yhi = 0;
  for (int e = 0; e < 20; ++e) {
    env.reset(g);
    const auto goal = env.task().goal();
    CHECK(goal[0] >= -0.1);
    CHECK(goal[0] < 0.1);
    CHECK(goal[1] >= 0.85);
    CHECK(goal[1] < 0.9);
    xlo = std::min(xlo, goal[0]), xhi = std::max(xhi, goal[0]), ylo = std::min(ylo, goal[1]),
    yhi = std::max(yhi, goal[1]);
  }
  CHECK(xhi - xlo > 0.1);
  CHECK(yhi - ylo > 0.025);
  plate_slide_env other;
  plare::rng g1(42), g2(42);
  CHECK(env.reset(g1) == other.reset(g2));
}

TEST_CASE(
    "plate-slide: the 3-D success rule with its 1.5 cm offset, reward at constructed states") {
  auto env = fixed_hand_env();
  plare::rng g(3);
  env.reset(g);
  const auto goal = env.task().goal();
  // the plate centre 1.5 cm above the goal plane: x-y distance 0.068 is sqrt(0.068^2 + 0.015^2)
  // = 0.0696 in 3-D (success), 0.069 is 0.0706 (not), 0.072 is 0.0735 (not)
  struct point {
    double xy, d3;
    bool success;
  };
  for (const point p :
       {point{0.068, 0.06963, true}, point{0.069, 0.07061, false}, point{0.072, 0.07355, false},
        point{0.0, 0.015, true}, point{0.04, 0.04272, true}}) {
    for (double angle : {-1.2, 0.4}) {  // directions from the goal reachable by the slides
      const double x = goal[0] + p.xy * std::sin(angle), y = goal[1] - p.xy * std::cos(angle);
      set_plate(env, x, y);
      CAPTURE(p.xy);
      CAPTURE(angle);
      const auto& o = env.full_observation();
      CHECK(norm(o[4] - o[36], o[5] - o[37], o[6] - o[38]) == doctest::Approx(p.d3).epsilon(1e-4));
      const auto ev = env.evaluate();
      CHECK(ev.success == p.success);
      CHECK(ev.reward ==
            doctest::Approx(plate_reward_by_hand(o, env.tcp(), env.init_tcp())).epsilon(1e-12));
      if (p.d3 < 0.05) CHECK(ev.reward == 10.0);
    }
  }
  // at the start, hand at its reset pose: a little reach reward, nothing for the plate
  set_plate(env, 0.0, 0.6);
  const double start = env.evaluate().reward;
  CHECK(start ==
        doctest::Approx(plate_reward_by_hand(env.full_observation(), env.tcp(), env.init_tcp()))
            .epsilon(1e-12));
  CHECK(start < 1.0);
  // the TCP right behind the plate: reach is ~1 and the reward grows as the plate nears the goal
  const std::array<double, 3> behind{0.0, 0.6 - 0.055, 0.075};
  for (int t = 0; t < 40; ++t)
    plare_test::steer(env, {behind[0], behind[1], behind[2] + 0.05}, -1.0, 10);
  set_plate(env, 0.0, 0.6);
  const auto& o = env.full_observation();
  const double near_start = env.evaluate().reward;
  CHECK(near_start ==
        doctest::Approx(plate_reward_by_hand(o, env.tcp(), env.init_tcp())).epsilon(1e-12));
  CHECK(near_start > start);
}

TEST_CASE("plate-slide: the expert succeeds, random actions do not") {
  const int n = plare_test::episode_count();
  const double expert =
      plare_test::success_rate<plate_slide_env>(plare::mujoco::plate_slide_expert, n, 2024);
  const double random = plare_test::success_rate<plate_slide_env>(nullptr, n, 2024);
  MESSAGE("plate-slide: expert success " << expert << ", random " << random << " (" << n
                                         << " episodes of 250 steps)");
  CHECK(expert >= 0.9);
  CHECK(random <= 0.1);
}

TEST_CASE("dynamics: the plate rests in the table plane until pushed, then slides into the goal") {
  auto env = fixed_hand_env();
  plare::rng g(5);
  env.reset(g);
  // untouched for 80 steps: it does not move (no gravity along its slides, nothing touches it)
  for (int t = 0; t < 80; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  const auto q = env.task().slides(env.data());
  CHECK(std::abs(q[0]) < 1e-9);
  CHECK(std::abs(q[1]) < 1e-9);
  // the expert: the plate follows the hand forward, stays at z 0.015, stops inside the goal
  Eigen::Vector4d a;
  int first = -1;
  for (int t = 0; t < 250 && first < 0; ++t) {
    plare::mujoco::plate_slide_expert(env.observation(), a);
    if (env.step(a).success) first = t + 1;
    CHECK(env.full_observation()[6] == doctest::Approx(0.015));
  }
  CHECK(first > 0);
  CHECK(first < 150);
  // the viscous slide damping (1 N s/m on 0.05 kg: time constant 0.05 s) stops it soon after
  // the hand lets go: lift the hand and let it settle
  for (int t = 0; t < 30; ++t)
    plare_test::steer(env, {env.hand_position()[0], env.hand_position()[1], 0.25}, -1);
  const auto before = env.task().slides(env.data());
  for (int t = 0; t < 20; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  const auto after = env.task().slides(env.data());
  CHECK(std::hypot(after[0] - before[0], after[1] - before[1]) < 1e-3);
}

TEST_CASE("plate-slide: save/restore replays a trajectory bit for bit in a fresh environment") {
  plate_slide_env env;
  plare::rng g(9);
  env.reset(g);
  Eigen::Vector4d a;
  for (int t = 0; t < 40; ++t) {
    plare::mujoco::plate_slide_expert(env.observation(), a);
    env.step(a);
  }
  const auto s = env.save_state();
  std::vector<Eigen::Vector4d> actions;
  std::vector<plare::vector<double>> obs;
  plare::rng noise(1);
  for (int t = 0; t < 60; ++t) {
    plare::mujoco::plate_slide_expert(env.observation(), a);
    for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.3 * plare::normal(noise), -1.0, 1.0);
    actions.push_back(a);
    env.step(a);
    obs.push_back(env.full_observation());
  }
  CHECK(env.task().slides(env.data())[1] > 0.05);  // the plate moved
  plate_slide_env fresh;
  plare::rng g2(1234);
  fresh.reset(g2);
  fresh.restore_state(s);
  bool same = true;
  for (std::size_t t = 0; t < actions.size(); ++t) {
    fresh.step(actions[t]);
    same = same && fresh.full_observation() == obs[t];
  }
  CHECK(same);
  CHECK(fresh.save_state() == env.save_state());
}

TEST_CASE("plate-slide: registry entry and the behaviour policies") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  const auto& t = r.find("plate-slide");
  CHECK(t.description == "slide the plate into the goal");
  for (const char* p : {"expert", "reach", "wide"}) CHECK(t.policies.count(p) == 1);
  auto any = t.make_environment({});
  CHECK(any.stateful());
  CHECK(any.renderable());
  CHECK(any.has_full_observation());

  plate_slide_env env;
  plare::rng g(31);
  Eigen::Vector4d a;
  for (int e = 0; e < 2; ++e) {
    // reach: hovers 10 cm over the push point behind the plate, which stays put
    env.reset(g);
    bool success = false;
    for (int k = 0; k < 250; ++k) {
      plare::mujoco::plate_slide_reach(env.observation(), a);
      success = env.step(a).success || success;
    }
    const auto& o = env.full_observation();
    CHECK_FALSE(success);
    CHECK(std::abs(o[5] - 0.6) < 0.01);
    CHECK(std::hypot(o[0] - o[4], o[1] - o[5] + 0.055) < 0.01);
    CHECK(o[2] - o[6] == doctest::Approx(0.13).epsilon(0.1));
    // wide: the plate goes forward, but to the wrong side of the goal
    env.reset(g);
    success = false;
    for (int k = 0; k < 250; ++k) {
      plare::mujoco::plate_slide_wide(env.observation(), a);
      success = env.step(a).success || success;
    }
    CHECK_FALSE(success);
    const auto& w = env.full_observation();
    CHECK(w[5] > 0.8);
    CHECK((w[4] - w[36]) * w[36] < 0);  // on the other side of the goal
    CHECK(std::abs(w[4] - w[36]) > 0.1);
  }
}

TEST_CASE("plate-slide: the VLM teachers' task description file says what the registry says") {
  std::ifstream in(std::string(PLARE_TEST_SOURCE_DIR) + "/../examples/prompts/plate-slide.txt");
  REQUIRE(in);
  std::string line;
  std::getline(in, line);
  CHECK(line == plare::mujoco::plate_slide_task::description);
}

TEST_CASE("plate-slide: start and solved frames differ where the plate was and where it went") {
  auto env = fixed_hand_env();
  plare::rng g(8);
  env.reset(g);
  plare::rgb_image start;
  try {
    start = env.render();
  } catch (const plare::error& e) {
    MESSAGE("rendering skipped: " << e.what());
    return;
  }
  Eigen::Vector4d a;
  bool solved = false;
  for (int t = 0; t < 250 && !solved; ++t) {
    plare::mujoco::plate_slide_expert(env.observation(), a);
    solved = env.step(a).success;
  }
  REQUIRE(solved);
  const auto done = env.render();
  // the plate's start, now bare table
  const double left =
      plare_test::region_change(env, start, done, {-0.04, 0.56, 0.0}, {0.04, 0.64, 0.03});
  const double still =
      plare_test::region_change(env, start, done, {0.45, 0.25, 0.0}, {0.6, 0.35, 0.0});
  MESSAGE("mean pixel change where the plate started " << left << ", elsewhere " << still);
  CHECK(left > 25.0);
  CHECK(still < 3.0);
}

TEST_CASE("dynamics: the free plate decays like 0.05 kg on damping 1 along both slides") {
  auto env = fixed_hand_env();
  plare::rng g(2);
  env.reset(g);
  for (int axis = 0; axis < 2; ++axis) {
    set_plate(env, 0.0, 0.7);
    env.data()->qvel[env.task().slide_dof(axis)] = 0.5;
    for (int t = 0; t < 4; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
    const double v = env.data()->qvel[env.task().slide_dof(axis)];
    REQUIRE(v > 0);
    // MuJoCo's Euler integrates damping implicitly: v <- v / (1 + h b / m) per 2.5 ms substep
    const double mass =
        0.0025 * 1.0 / (std::pow(0.5 / v, 1.0 / 20) - 1);  // plate 0.05 + armature 0.001
    CAPTURE(axis);
    MESSAGE("plate mass from its decay along axis " << axis << ": " << mass << " kg");
    CHECK(mass == doctest::Approx(0.051).epsilon(0.01));
  }
}

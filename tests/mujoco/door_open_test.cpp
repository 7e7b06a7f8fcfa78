// SPDX-License-Identifier: MIT
// door-open (tasks.md 3.2): observation, success window and reward at constructed states, the
// expert against random actions, the dynamics of the door, replay, the behaviour policies.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <numbers>
#include <plare/mujoco/door_open.hpp>
#include <plare/mujoco/tasks.hpp>
#include <vector>

#include "task_episodes.hpp"

using plare::mujoco::door_open_env;
using plare_test::hamacher_by_hand;
using plare_test::tol_by_hand;

static_assert(plare::Environment<door_open_env>);
static_assert(plare::StatefulEnvironment<door_open_env>);
static_assert(plare::RenderableEnvironment<door_open_env>);

namespace {
constexpr double pi = std::numbers::pi;

door_open_env fixed_hand_env() {
  plare::mujoco::sawyer_config c;
  c.randomize_hand = false;
  return door_open_env(c);
}
void set_angle(door_open_env& env, double theta) {
  env.data()->qpos[env.task().hinge_qpos()] = theta;
  env.data()->qvel[env.task().hinge_dof()] = 0;
  env.refresh();
}
/// The handle point by tasks.md 3.2: hinge (x0 - 0.185, y0 - 0.1) + Rz(theta) (0.380, -0.112).
std::array<double, 3> handle_by_hand(double x0, double y0, double theta) {
  return {x0 - 0.185 + 0.38 * std::cos(theta) + 0.112 * std::sin(theta),
          y0 - 0.1 + 0.38 * std::sin(theta) - 0.112 * std::cos(theta), 0.15};
}
/// tasks.md 3.2's reward from the 39-dim observation, the hinge angle and the gripper action.
double door_reward_by_hand(const plare::vector<double>& obs, double theta, double a3) {
  const double hx = obs[0], hy = obs[1], hz = obs[2], ox = obs[4], oy = obs[5], oz = obs[6];
  if (std::abs(ox - obs[36]) <= 0.08) return 10.0;
  const double grab = (std::clamp(a3, -1.0, 1.0) + 1) / 2;
  const double r = std::sqrt((hx - ox + 0.05) * (hx - ox + 0.05) + (hy - oy) * (hy - oy));
  const double floor = r <= 0.12 ? 0.0 : 0.04 * std::log(r - 0.12) + 0.4;
  const double above = hz >= floor ? 1.0 : tol_by_hand(floor - hz, 0, 0.01, floor / 2);
  const double dx = hx - ox, dy = hy - oy - 0.03, dz = hz - oz + 0.01;
  const double in_place = tol_by_hand(std::sqrt(dx * dx + dy * dy + dz * dz), 0, 0.06, 0.5);
  const double ready = hamacher_by_hand(above, in_place);
  const double opened =
      0.2 * (theta < -pi / 90) + 0.8 * tol_by_hand(2 * pi / 3 - std::abs(theta), 0, 0.5, pi / 3);
  return 2 * hamacher_by_hand(ready, grab) + 8 * opened;
}
}  // namespace

TEST_CASE("door-open: observation layout, handle point and goal by tasks.md 3.2") {
  auto env = fixed_hand_env();
  CHECK(env.observation_dim() == 35);
  CHECK(env.state_dim() == 2 + 10 + 10 + 0 + 2 + 7 + 10 + 18 + 2);
  plare::rng g(12);
  const auto& obs = env.reset(g);
  const auto& full = env.full_observation();
  for (int i = 0; i < 18; ++i) CHECK(obs[i] == full[i]);
  for (int i = 18; i < 35; ++i) CHECK(obs[i] == full[i + 4]);
  for (int i = 0; i < 18; ++i) CHECK(full[18 + i] == full[i]);  // prev = curr at reset
  const auto [x0, y0] = env.task().safe_position();
  // shut: the handle point at (x0 + 0.195, y0 - 0.212, 0.15), quaternion (x, y, z, w) = identity
  CHECK(std::abs(env.task().angle(env.data())) < 2e-3);
  CHECK(full[4] == doctest::Approx(x0 + 0.195).epsilon(1e-3));
  CHECK(full[5] == doctest::Approx(y0 - 0.212).epsilon(1e-3));
  CHECK(full[6] == doctest::Approx(0.15).epsilon(1e-9));
  CHECK(full[10] == doctest::Approx(1.0).epsilon(1e-6));
  for (int i = 11; i < 18; ++i) CHECK(full[i] == 0.0);
  CHECK(full[36] == doctest::Approx(x0 - 0.3));
  CHECK(full[37] == doctest::Approx(y0 - 0.45));
  CHECK(full[38] == doctest::Approx(0.15));
  // at any angle: hinge + Rz(theta) (0.38, -0.112); the quaternion is Rz(theta) in (x, y, z, w)
  for (double theta : {-0.5, -1.0, -1.373, -pi / 2, -2.0}) {
    set_angle(env, theta);
    const auto want = handle_by_hand(x0, y0, theta);
    CAPTURE(theta);
    for (int i = 0; i < 3; ++i) CHECK(full[4 + i] == doctest::Approx(want[i]).epsilon(1e-9));
    CHECK(full[7] == doctest::Approx(0.0).scale(1));
    CHECK(full[8] == doctest::Approx(0.0).scale(1));
    CHECK(full[9] == doctest::Approx(std::sin(theta / 2)).epsilon(1e-9));
    CHECK(full[10] == doctest::Approx(std::cos(theta / 2)).epsilon(1e-9));
  }
}

TEST_CASE("door-open: reset randomisation x0 in [0, 0.1], y0 in [0.85, 0.95], door shut, seeded") {
  door_open_env env;
  plare::rng g(6);
  double xlo = 1, xhi = -1, ylo = 2, yhi = 0;
  int shut = 0;
  for (int e = 0; e < 20; ++e) {
    env.reset(g);
    const auto [x0, y0] = env.task().safe_position();
    CHECK(x0 >= 0.0);
    CHECK(x0 < 0.1);
    CHECK(y0 >= 0.85);
    CHECK(y0 < 0.95);
    xlo = std::min(xlo, x0), xhi = std::max(xhi, x0), ylo = std::min(ylo, y0),
    yhi = std::max(yhi, y0);
    // shut, though CPL's randomised hand reset (after the door is placed) may sweep through the
    // handle and nudge it open, as it may in the reference
    const double theta = env.task().angle(env.data());
    CHECK(theta <= 0.002);
    CHECK(theta > -0.5);
    shut += std::abs(theta) < 0.002;
    // the safe is where the state says: the model's body position follows the random values
    const int safe = mj_name2id(env.model(), mjOBJ_BODY, "plr_safe");
    CHECK(env.data()->xpos[3 * safe] == x0);
    CHECK(env.data()->xpos[3 * safe + 1] == y0);
  }
  CHECK(shut >= 14);
  CHECK(xhi - xlo > 0.05);
  CHECK(yhi - ylo > 0.05);
  door_open_env other;
  plare::rng g1(42), g2(42);
  CHECK(env.reset(g1) == other.reset(g2));
}

TEST_CASE("door-open: success is the angle window, reward by tasks.md at constructed states") {
  auto env = fixed_hand_env();
  plare::rng g(3);
  env.reset(g);
  const auto [x0, y0] = env.task().safe_position();
  // tasks.md 3.2: |o_x - g_x| <= 0.08 <=> theta in [-1.799, -1.373]; by hand, o_x - g_x at:
  //   -1.6: -0.185 + 0.38 cos(-1.6) + 0.112 sin(-1.6) + 0.3 = -0.0080   -> success
  //   -2.0: -0.185 - 0.1581 - 0.1018 + 0.3 = -0.1450 (the joint limit)   -> not
  //   -1.2: -0.185 + 0.1377 - 0.1044 + 0.3 = +0.1483                     -> not
  struct point {
    double theta, dx;
    bool success;
  };
  for (const point p :
       {point{-1.6, -0.0080, true}, point{-2.0, -0.1450, false}, point{-1.2, 0.1483, false},
        point{-1.38, 0.0771, true}, point{-1.79, -0.0770, true}, point{0.0, 0.495, false}}) {
    set_angle(env, p.theta);
    CAPTURE(p.theta);
    const auto& o = env.full_observation();
    CHECK(o[4] - o[36] == doctest::Approx(p.dx).epsilon(2e-3));
    CHECK(env.evaluate().success == p.success);
    if (p.success) CHECK(env.evaluate().reward == 10.0);
  }
  // the reward away from success, against the formula computed here, for both gripper commands
  for (double theta : {0.0, -0.03, -0.5, -1.0, -1.2, -2.0})
    for (double a3 : {-1.0, 0.2, 1.0}) {
      set_angle(env, theta);
      CAPTURE(theta);
      CAPTURE(a3);
      const double want = door_reward_by_hand(env.full_observation(), theta, a3);
      CHECK(env.evaluate({0, 0, 0, a3}).reward == doctest::Approx(want).epsilon(1e-12));
    }
  // shut door, hand at its start: the funnel leaves only a little; the door opened to -1.2 rad
  // earns most of the opening term (0.2 + 0.8 tol(2 pi/3 - 1.2, [0, 0.5], pi/3) = 0.2 + 0.8 *
  // 1/(1 + 9 (0.394/1.047)^2))
  set_angle(env, 0.0);
  CHECK(env.evaluate({0, 0, 0, 1}).reward < 2.0);
  set_angle(env, -1.2);
  const double d = (2 * pi / 3 - 1.2 - 0.5) / (pi / 3);
  CHECK(env.evaluate({0, 0, 0, -1}).reward >= 8 * (0.2 + 0.8 / (1 + 9 * d * d)) - 1e-12);
  // the hand in place behind the handle (3 cm behind, 1 cm below it), gripper closed: ready and
  // grab are both ~1, so the reward is ~2 at a shut door
  set_angle(env, 0.0);
  const auto h = handle_by_hand(x0, y0, 0.0);
  for (int t = 0; t < 60; ++t) plare_test::steer(env, {h[0] + 0.01, h[1] + 0.02, h[2] + 0.2}, 1.0);
  for (int t = 0; t < 40; ++t)
    plare_test::steer(env, {h[0] + 0.01, h[1] + 0.02, h[2] - 0.01}, 1.0, 10);
  const double theta = env.task().angle(env.data());
  CHECK(std::abs(theta) < 0.05);
  const double want = door_reward_by_hand(env.full_observation(), theta, 1.0);
  CHECK(env.evaluate({0, 0, 0, 1}).reward == doctest::Approx(want).epsilon(1e-12));
  CHECK(want > 1.5);
}

TEST_CASE("door-open: the expert succeeds, random actions do not") {
  const int n = plare_test::episode_count();
  const double expert =
      plare_test::success_rate<door_open_env>(plare::mujoco::door_open_expert, n, 2024);
  const double random = plare_test::success_rate<door_open_env>(nullptr, n, 2024);
  MESSAGE("door-open: expert success " << expert << ", random " << random << " (" << n
                                       << " episodes of 250 steps)");
  CHECK(expert >= 0.9);
  CHECK(random <= 0.1);
}

TEST_CASE("dynamics: the door expert swings the door into the success window within 250 steps") {
  door_open_env env;
  plare::rng g(77);
  Eigen::Vector4d a;
  for (int e = 0; e < 6; ++e) {
    env.reset(g);
    int first = -1;
    double widest = 0, most_shut = -1;
    for (int t = 0; t < 250 && first < 0; ++t) {
      plare::mujoco::door_open_expert(env.observation(), a);
      const bool s = env.step(a).success;
      const double theta = env.task().angle(env.data());
      widest = std::min(widest, theta), most_shut = std::max(most_shut, theta);
      if (s) {
        first = t + 1;
        CHECK(theta <= -1.37);  // success is the window, whatever step reaches it
        CHECK(theta >= -1.80);
      }
    }
    CAPTURE(e);
    CHECK(first > 0);
    CHECK(first < 200);
    CHECK(widest >= -2.01);    // the hinge limit holds against the arm
    CHECK(most_shut <= 0.01);  // and so does the shut stop
  }
}

TEST_CASE("door-open: save/restore replays a trajectory bit for bit in a fresh environment") {
  door_open_env env;
  plare::rng g(9);
  env.reset(g);
  Eigen::Vector4d a;
  for (int t = 0; t < 50; ++t) {
    plare::mujoco::door_open_expert(env.observation(), a);
    env.step(a);
  }
  const auto s = env.save_state();
  std::vector<Eigen::Vector4d> actions;
  std::vector<plare::vector<double>> obs;
  plare::rng noise(1);
  for (int t = 0; t < 60; ++t) {
    plare::mujoco::door_open_expert(env.observation(), a);
    for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.3 * plare::normal(noise), -1.0, 1.0);
    actions.push_back(a);
    env.step(a);
    obs.push_back(env.full_observation());
  }
  CHECK(env.task().angle(env.data()) < -0.2);  // the door moved
  door_open_env fresh;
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

TEST_CASE("door-open: registry entry and the behaviour policies") {
  plare::task_registry r;
  plare::mujoco::register_tasks(r);
  const auto& t = r.find("door-open");
  CHECK(t.description == "open the door of the safe");
  for (const char* p : {"expert", "reach", "push-closed", "partial"})
    CHECK(t.policies.count(p) == 1);
  auto any = t.make_environment({});
  CHECK(any.stateful());
  CHECK(any.renderable());
  CHECK(any.has_full_observation());

  door_open_env env;
  plare::rng g(31);
  Eigen::Vector4d a;
  for (int e = 0; e < 2; ++e) {
    // reach: gets over the handle, the door stays shut
    env.reset(g);
    bool success = false;
    for (int k = 0; k < 250; ++k) {
      plare::mujoco::door_open_reach(env.observation(), a);
      success = env.step(a).success || success;
    }
    const auto& o = env.full_observation();
    CHECK_FALSE(success);
    CHECK(std::abs(env.task().angle(env.data())) < 0.02);
    CHECK(std::hypot(o[0] - o[4] - 0.01, o[1] - o[5] - 0.02) < 0.01);
    CHECK(o[2] - o[6] == doctest::Approx(0.1).epsilon(0.2));
    // push-closed: ends pressing the shut panel, 2 cm in front of its face
    env.reset(g);
    success = false;
    for (int k = 0; k < 250; ++k) {
      plare::mujoco::door_open_push_closed(env.observation(), a);
      success = env.step(a).success || success;
    }
    CHECK_FALSE(success);
    CHECK(std::abs(env.task().angle(env.data())) < 0.02);
    const double face = env.task().safe_position()[1] - 0.11;
    CHECK(env.hand_position()[1] == doctest::Approx(face - 0.02).epsilon(0.01 / face));
    // partial: opens part of the way, never into the window
    env.reset(g);
    success = false;
    double widest = 0;
    for (int k = 0; k < 250; ++k) {
      plare::mujoco::door_open_partial(env.observation(), a);
      success = env.step(a).success || success;
      widest = std::min(widest, env.task().angle(env.data()));
    }
    CHECK_FALSE(success);
    CHECK(widest < -0.6);
    CHECK(widest > -1.2);
  }
}

TEST_CASE("door-open: the VLM teachers' task description file says what the registry says") {
  std::ifstream in(std::string(PLARE_TEST_SOURCE_DIR) + "/../examples/prompts/door-open.txt");
  REQUIRE(in);
  std::string line;
  std::getline(in, line);
  CHECK(line == plare::mujoco::door_open_task::description);
}

TEST_CASE("door-open: start and solved frames differ where the door swings, nowhere else") {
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
    plare::mujoco::door_open_expert(env.observation(), a);
    solved = env.step(a).success;
  }
  REQUIRE(solved);
  const auto done = env.render();
  const auto [x0, y0] = env.task().safe_position();
  const double hx = x0 - 0.185, hy = y0 - 0.1;  // the hinge
  // the middle of the swung-out door (theta about -pi/2: along -y from the hinge)
  const double swung = plare_test::region_change(env, start, done, {hx - 0.02, hy - 0.25, 0.08},
                                                 {hx + 0.02, hy - 0.12, 0.22});
  // the near-left corner of the table, far from door and arm
  const double still =
      plare_test::region_change(env, start, done, {0.45, 0.25, 0.0}, {0.6, 0.35, 0.0});
  MESSAGE("mean pixel change where the door swings " << swung << ", elsewhere " << still);
  CHECK(swung > 25.0);
  CHECK(still < 3.0);
}

TEST_CASE("dynamics: the free door decays like 2.23 kg with Izz ~0.15 kg m^2 on damping 2") {
  auto env = fixed_hand_env();
  plare::rng g(2);
  env.reset(g);
  const int door = mj_name2id(env.model(), mjOBJ_BODY, "plr_door");
  CHECK(env.model()->body_mass[door] == doctest::Approx(2.23).epsilon(0.01));  // tasks.md 3.2
  // swinging at -1 rad/s at theta = -0.3 (the hand at its reset pose, 10 cm clear): the
  // vertical hinge sees no gravity, only its damping b = 2, so omega decays as exp(-t b / I)
  set_angle(env, -0.3);
  env.data()->qvel[env.task().hinge_dof()] = -1.0;
  for (int t = 0; t < 4; ++t) env.step(Eigen::Vector4d(0, 0, 0, -1));
  const double omega = env.data()->qvel[env.task().hinge_dof()];
  REQUIRE(omega < 0);
  // MuJoCo's Euler integrates damping implicitly: omega <- omega / (1 + h b / I) per substep
  const double inertia =
      0.0025 * 2.0 / (std::pow(-1.0 / omega, 1.0 / 20) - 1);  // Izz + armature 0.001
  MESSAGE("door inertia about the hinge from its decay: " << inertia << " kg m^2");
  CHECK(inertia == doctest::Approx(0.151).epsilon(0.02));  // tasks.md 3.2: Izz ~0.150 (derived)
}

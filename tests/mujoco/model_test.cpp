// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/mujoco/assets.hpp>
#include <plare/mujoco/model.hpp>
#include <string>

TEST_CASE("mujoco: the library matches the headers, models load from strings") {
  CHECK_NOTHROW(plare::mujoco::check_version());
  auto m = plare::mujoco::load_model_from_string(
      "<mujoco><worldbody><body name='b'><freejoint/><geom "
      "size='0.1'/></body></worldbody></mujoco>",
      "tiny.xml");
  REQUIRE(m);
  CHECK(m->nq == 7);
  auto d = plare::mujoco::make_data(m.get());
  mj_step(m.get(), d.get());
  CHECK(d->qpos[2] < 0);  // it falls
  CHECK(plare::mujoco::require_id(m.get(), mjOBJ_BODY, "b") == 1);
  CHECK_THROWS_WITH_AS(plare::mujoco::require_id(m.get(), mjOBJ_BODY, "nope"),
                       doctest::Contains("'nope'"), plare::error);
}

TEST_CASE("mujoco: a broken MJCF gives a clear error carrying MuJoCo's message") {
  // an unknown geom type
  try {
    plare::mujoco::load_model_from_string(
        "<mujoco><worldbody><geom type='blob' size='1'/></worldbody></mujoco>", "broken.xml");
    FAIL("a broken model loaded");
  } catch (const plare::error& e) {
    const std::string what = e.what();
    CHECK(what.find("broken.xml") != std::string::npos);
    CHECK(what.find("could not load") != std::string::npos);
    CHECK(what.find("blob") != std::string::npos);  // MuJoCo names the bad value
  }
  // malformed XML
  CHECK_THROWS_WITH_AS(plare::mujoco::load_model_from_string("<mujoco><worldbody>", "cut.xml"),
                       doctest::Contains("cut.xml"), plare::error);
}

TEST_CASE("mujoco: the Sawyer drawer model compiles with the expected structure") {
  auto m = plare::mujoco::load_model_from_string(
      plare::mujoco::sawyer_model_xml("t", plare::mujoco::drawer_xml), "drawer.xml");
  // 7 arm hinges + 2 finger slides + the drawer slide
  CHECK(m->nq == 10);
  CHECK(m->nu == 2);
  CHECK(m->nmocap == 1);
  CHECK(m->opt.timestep == doctest::Approx(0.0025));
  // the drawer's moving mass (tasks.md 3.1)
  const int drawer = plare::mujoco::require_id(m.get(), mjOBJ_BODY, "plr_drawer");
  CHECK(m->body_mass[drawer] == doctest::Approx(0.38));
  // the arm's links weigh like the Sawyer's (~18.7 kg)
  double arm = 0;
  for (int b = 0; b < m->nbody; ++b) {
    const std::string n =
        mj_id2name(m.get(), mjOBJ_BODY, b) ? mj_id2name(m.get(), mjOBJ_BODY, b) : "";
    if (n.rfind("plr_link", 0) == 0) arm += m->body_mass[b];
  }
  CHECK(arm == doctest::Approx(18.7).epsilon(0.01));
  // no arm link collides (tasks.md 2.1)
  for (int g = 0; g < m->ngeom; ++g) {
    const int b = m->geom_bodyid[g];
    const std::string n =
        mj_id2name(m.get(), mjOBJ_BODY, b) ? mj_id2name(m.get(), mjOBJ_BODY, b) : "";
    if (n.rfind("plr_link", 0) == 0) {
      CHECK(m->geom_contype[g] == 0);
      CHECK(m->geom_conaffinity[g] == 0);
    }
  }
}

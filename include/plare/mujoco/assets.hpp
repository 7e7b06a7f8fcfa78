// SPDX-License-Identifier: MIT
/// @file mujoco/assets.hpp
/// @brief plare's own MJCF, embedded as raw string literals: a Sawyer-like 7-joint arm on a
///        pedestal with a two-finger gripper driven by a mocap weld, the table, and task objects.
///        Primitives only (capsules, boxes, cylinders, spheres), our own names (prefix `plr_`).
///
/// World frame: +z up, robot base at the origin, the table top at z = 0 spanning x in [-0.7, 0.7],
/// y in [0.2, 1.0]; +y points away from the robot (tasks.md 1.8).
///
/// The arm (7 hinges, 18.7 kg of links, damping 10) does not collide with anything; it gives the
/// hand a realistic effective mass and the look of a robot. Its zero pose already holds the hand at
/// the reset position (0, 0.6, 0.2) with the fingers pointing down, so the 250-substep hand reset
/// starts from a consistent configuration. The hand frame follows tasks.md 2.2: local x is world
/// down, local y is world y, local z is world +x (the mocap quaternion (1, 0, 1, 0)).
///
/// Gripper (tasks.md 1.3, 2.2): right finger on the robot side (-y), slide [0, 0.04]; left finger
/// on the far side (+y), slide [-0.03, 0]; armature 100, damping 1000; position servos kp 400 with
/// ctrl in [-1, 1]; open pad gap 8.8 cm, closed gap 1.8 cm. Only the palm, claws and pads collide
/// (contype/conaffinity bit 1), like the original.
///
/// The weld (solref 0.05 s, damping ratio 0.3) is 1.8 times as stiff as MetaWorld's (0.02 s,
/// ratio 1; MuJoCo's stiffness goes as 1 / (timeconst x ratio)^2) with far less damping. MuJoCo's
/// mocap bodies have zero velocity, so the weld damping acts on the hand's absolute velocity: at
/// full speed (0.8 m/s) MetaWorld's weld trails the mocap by ~2.6 cm, ours by < 0.5 cm (tests
/// check <= 1 cm), while the hand still rests on a surface it is pushed into ~1 cm deep, as the
/// original's does. The upper-arm roll is sprung and damped so that the arm's one redundant
/// degree of freedom (the elbow swivel) does not wander.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/assets.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <string>
#include <string_view>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE
namespace detail {}  // namespace detail
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// The corner camera `plr_corner` every Sawyer task renders from: at (0.9, 0.3, 0.62), looking at
/// (-0.02, 0.72, 0.06) (forward (-0.796, 0.363, -0.484)), fovy 42, upright (image up has world +z,
/// image right is +y: the robot is on the left, the far end of the table on the right).
/// It sees the robot on the left and the drawer from its +x side, so the drawer slides out
/// sideways in the image (towards the left) rather than towards the camera.
///
/// PLARE's view `plr_corner2` (tasks.md 1.7, algorithm.md D.1): MetaWorld's `corner2` as CPL and
/// PLARE zoom it, at (1.5, -0.35, 1.1), fovy 20, the orientation of euler (3.9, 2.3, 0.6) rolled
/// by 180 degrees about its axis (forward (-0.746, 0.458, -0.484), axis on the table at (-0.20,
/// 0.69)). MetaWorld's own camera has its up vector pointing down and relies on mujoco-py's
/// bottom-up buffer to come out upright, mirrored left-right; rolled, ours is upright and shows
/// the scene as it is (not mirrored). The goal site is in group 3, which is not drawn.
inline constexpr std::string_view corner_camera_xml = R"(
    <camera name="plr_corner" mode="fixed" pos="0.9 0.3 0.62" fovy="42"
            xyaxes="0.4153 0.9097 0  -0.4407 0.2012 0.8748"/>
    <camera name="plr_corner2" mode="fixed" pos="1.5 -0.35 1.1" fovy="20"
            xyaxes="0.5499 0.8332 -0.0584  -0.3762 0.3095 0.8733"/>
)";

/// Camera names every Sawyer task renders from (model camera `plr_<name>`): "corner" (the
/// default of `plare render`) and "corner2" (PLARE's, the default of VLM labelling).
inline constexpr std::string_view sawyer_cameras[] = {"corner", "corner2"};

namespace detail {

inline constexpr std::string_view sawyer_head = R"(
  <compiler angle="radian" inertiafromgeom="auto" autolimits="true"/>
  <option timestep="0.0025" iterations="50" tolerance="1e-10" solver="Newton" jacobian="dense" cone="elliptic"/>
  <size njmax="1000" nconmax="300"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="plr_floor_tex" type="2d" builtin="checker" rgb1="0.42 0.44 0.47" rgb2="0.36 0.38 0.41" width="256" height="256"/>
    <material name="plr_floor_mat" texture="plr_floor_tex" texrepeat="6 6"/>
    <texture name="plr_sky" type="skybox" builtin="gradient" rgb1="0.75 0.80 0.86" rgb2="0.35 0.40 0.48" width="64" height="64"/>
  </asset>
  <default>
    <default class="plr_arm">
      <joint type="hinge" damping="10" limited="true"/>
      <geom contype="0" conaffinity="0" group="1" rgba="0.62 0.12 0.12 1"/>
    </default>
    <default class="plr_arm_dark">
      <geom contype="0" conaffinity="0" group="1" rgba="0.12 0.12 0.13 1"/>
    </default>
    <default class="plr_claw">
      <geom type="box" size="0.045 0.003 0.015" condim="4" margin="0.001" solimp="0.8 0.9 0.01" solref="0.02 1"
            contype="1" conaffinity="1" rgba="0.25 0.25 0.27 1"/>
      <joint type="slide" axis="0 1 0" armature="100" damping="1000" limited="true"/>
    </default>
    <default class="plr_pad">
      <geom type="box" size="0.045 0.003 0.015" condim="4" margin="0.001" friction="2 0.1 0.002"
            solimp="0.95 0.99 0.01" solref="0.01 1" contype="1" conaffinity="1" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="plr_table">
      <geom contype="0" conaffinity="1" rgba="0.55 0.42 0.30 1"/>
    </default>
    <default class="plr_object">
      <geom condim="3" solimp="0.99 0.99 0.01" solref="0.01 1" contype="1" conaffinity="1"/>
    </default>
  </default>
)";

inline constexpr std::string_view sawyer_world = R"(
    <!-- no shadows: under llvmpipe they triple the time of a frame (50 vs 17 ms at 200x200) -->
    <light name="plr_key" pos="0.6 -0.4 2.2" dir="-0.3 0.4 -1" directional="true" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <geom name="plr_floor" type="plane" pos="0 0 -0.913" size="3 3 0.1" material="plr_floor_mat" contype="0" conaffinity="1"/>

    <!-- the arm: shoulder S = (0, 0.08, 0.32), elbow E = (0, 0.294, 0.716), wrist W = (0, 0.6, 0.32) at qpos 0 -->
    <body name="plr_pedestal" pos="0 0 0">
      <geom class="plr_arm_dark" type="cylinder" pos="0 0 -0.46" size="0.12 0.45"/>
      <geom class="plr_arm_dark" type="cylinder" pos="0 0 0.04" size="0.13 0.04"/>
      <geom class="plr_arm_dark" type="box" pos="0 -0.22 -0.75" size="0.12 0.1 0.16"/>
      <body name="plr_link0" pos="0 0 0.08" childclass="plr_arm">
        <inertial pos="0 0.02 0.12" mass="5.3" diaginertia="0.07 0.07 0.03"/>
        <joint name="plr_j0" axis="0 0 1" range="-3.05 3.05"/>
        <geom type="capsule" fromto="0 0 0.02 0 0 0.2" size="0.075"/>
        <geom type="capsule" fromto="0 0 0.24 0 0.08 0.24" size="0.07"/>
        <body name="plr_link1" pos="0 0.08 0.24">
          <inertial pos="0 0.03 0.05" mass="4.5" diaginertia="0.04 0.04 0.03"/>
          <joint name="plr_j1" axis="1 0 0" range="-3.05 3.05"/>
          <geom type="capsule" fromto="-0.085 0 0 0.085 0 0" size="0.07" class="plr_arm_dark"/>
          <body name="plr_link2" pos="0 0 0">
            <inertial pos="0 0.107 0.198" mass="3.0" diaginertia="0.05 0.05 0.006"/>
            <joint name="plr_j2" axis="0 0.4755 0.8797" range="-3.05 3.05" stiffness="30" damping="40"/>
            <geom type="capsule" fromto="0 0 0 0 0.214 0.396" size="0.06"/>
            <body name="plr_link3" pos="0 0.214 0.396">
              <inertial pos="0 0 0" mass="2.5" diaginertia="0.01 0.01 0.01"/>
              <joint name="plr_j3" axis="1 0 0" range="-3.05 3.05"/>
              <geom type="capsule" fromto="-0.07 0 0 0.07 0 0" size="0.058" class="plr_arm_dark"/>
              <body name="plr_link4" pos="0 0 0">
                <inertial pos="0 0.153 -0.198" mass="1.6" diaginertia="0.03 0.03 0.003"/>
                <joint name="plr_j4" axis="0 0.6114 -0.7913" range="-3.05 3.05"/>
                <geom type="capsule" fromto="0 0 0 0 0.306 -0.396" size="0.05"/>
                <body name="plr_link5" pos="0 0.306 -0.396">
                  <inertial pos="0 0 0" mass="1.2" diaginertia="0.004 0.004 0.004"/>
                  <joint name="plr_j5" axis="1 0 0" range="-3.05 3.05"/>
                  <geom type="capsule" fromto="-0.055 0 0 0.055 0 0" size="0.05" class="plr_arm_dark"/>
                  <body name="plr_link6" pos="0 0 0">
                    <inertial pos="0 0 -0.04" mass="0.6" diaginertia="0.001 0.001 0.001"/>
                    <joint name="plr_j6" axis="0 0 1" range="-4.71 4.71"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 -0.065" size="0.045"/>
                    <!-- the hand: local x down, local y = world y, local z = world +x -->
                    <body name="plr_hand" pos="0 0 -0.12" quat="0.70710678 0 0.70710678 0">
                      <inertial pos="-0.06 0 0" mass="0.6" diaginertia="0.0012 0.0012 0.0012"/>
                      <geom name="plr_flange" type="cylinder" fromto="-0.1 0 0 -0.055 0 0" size="0.035" class="plr_arm_dark"/>
                      <geom name="plr_palm" type="box" pos="-0.0658 0 -0.0085" size="0.0268 0.053 0.033"
                            contype="1" conaffinity="1" condim="4" margin="0.001" rgba="0.2 0.2 0.22 1" group="1"/>
                      <site name="plr_hand_site" pos="0 0 0" size="0.005" group="3"/>
                      <body name="plr_right_claw" pos="0 -0.05 0" childclass="plr_claw">
                        <inertial pos="0 0 0" mass="0.0162" diaginertia="1.3e-6 1.2e-5 1.1e-5"/>
                        <joint name="plr_r_close" range="0 0.04"/>
                        <geom name="plr_right_claw_geom"/>
                        <geom name="plr_right_pad" class="plr_pad" pos="0 0.003 0"/>
                        <site name="plr_right_tip" pos="0.045 0 0" size="0.004" group="3"/>
                      </body>
                      <body name="plr_left_claw" pos="0 0.05 0" childclass="plr_claw">
                        <inertial pos="0 0 0" mass="0.0162" diaginertia="1.3e-6 1.2e-5 1.1e-5"/>
                        <joint name="plr_l_close" range="-0.03 0"/>
                        <geom name="plr_left_claw_geom"/>
                        <geom name="plr_left_pad" class="plr_pad" pos="0 -0.003 0"/>
                        <site name="plr_left_tip" pos="0.045 0 0" size="0.004" group="3"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="plr_mocap" mocap="true" pos="0 0.6 0.2" quat="0.70710678 0 0.70710678 0"/>
)";

inline constexpr std::string_view sawyer_tail = R"(
  <equality>
    <weld name="plr_hand_weld" body1="plr_mocap" body2="plr_hand" solref="0.05 0.3"/>
  </equality>
  <actuator>
    <position name="plr_r_servo" joint="plr_r_close" kp="400" ctrllimited="true" ctrlrange="-1 1"/>
    <position name="plr_l_servo" joint="plr_l_close" kp="400" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
)";

}  // namespace detail

/// The plain table of drawer-open, door-open and plate-slide (tasks.md 1.8, basic_scene): top at
/// z = 0, x in [-0.7, 0.7], y in [0.2, 1.0], 12 cm retaining walls. Table geoms collide with
/// objects and the gripper but not with each other (contype 0, conaffinity 1).
inline constexpr std::string_view plain_table_xml = R"(
    <!-- table: top at z = 0, x in [-0.7, 0.7], y in [0.2, 1.0], 12 cm retaining walls -->
    <body name="plr_table" pos="0 0.6 0">
      <geom name="plr_table_top" class="plr_table" type="box" pos="0 0 -0.46" size="0.7 0.4 0.46"/>
      <geom name="plr_wall_near" class="plr_table" type="box" pos="0 -0.39 0.06" size="0.7 0.01 0.06" rgba="0.45 0.33 0.23 1"/>
      <geom name="plr_wall_far" class="plr_table" type="box" pos="0 0.39 0.06" size="0.7 0.01 0.06" rgba="0.45 0.33 0.23 1"/>
      <geom name="plr_wall_left" class="plr_table" type="box" pos="-0.69 0 0.06" size="0.01 0.38 0.06" rgba="0.45 0.33 0.23 1"/>
      <geom name="plr_wall_right" class="plr_table" type="box" pos="0.69 0 0.06" size="0.01 0.38 0.06" rgba="0.45 0.33 0.23 1"/>
    </body>

)";

/// The MJCF of a Sawyer task: the shared robot and camera, a table (`table`: worldbody elements;
/// sweep-into brings its table with a hole), the task's own worldbody elements (`objects`) and
/// top-level sections (`extra`, e.g. sensors).
inline std::string sawyer_model_xml(std::string_view model_name, std::string_view objects,
                                    std::string_view extra = {},
                                    std::string_view table = plain_table_xml) {
  std::string x;
  x.reserve(16384);
  x += "<mujoco model=\"";
  x += model_name;
  x += "\">";
  x += detail::sawyer_head;
  x += "  <worldbody>";
  x += detail::sawyer_world;
  x += table;
  x += corner_camera_xml;
  x += objects;
  x += "  </worldbody>";
  x += detail::sawyer_tail;
  x += extra;
  x += "</mujoco>\n";
  return x;
}

/// The drawer of drawer-open (tasks.md 3.1), case body `plr_drawer_case` at (x0, 0.9, 0) (x0 is
/// set per episode), open at the front (-y); the moving drawer `plr_drawer` (0.38 kg) on the slide
/// `plr_drawer_slide` (axis +y, range [-0.16, 0], damping 2, armature 0.001), world (x0, 0.89,
/// 0.09) when closed; handle bar along x at drawer-frame y = -0.15 (world 0.74 + q). The goal
/// site `plr_goal` (hidden, group 3) is moved to the goal each step. The slide's limit is stiffer
/// than MuJoCo's default (solref 0.005, solimp 0.99..0.999): with the default the weld drags the
/// heavy arm's hand, and the drawer with it, 14 cm past the stop.
inline constexpr std::string_view drawer_xml = R"(
    <body name="plr_drawer_case" pos="0 0.9 0">
      <geom name="plr_case_side_l" class="plr_object" type="box" pos="-0.11 0 0.084" size="0.008 0.1 0.084" rgba="0.30 0.45 0.55 1"/>
      <geom name="plr_case_side_r" class="plr_object" type="box" pos="0.11 0 0.084" size="0.008 0.1 0.084" rgba="0.30 0.45 0.55 1"/>
      <geom name="plr_case_back" class="plr_object" type="box" pos="0 0.092 0.076" size="0.102 0.008 0.076" rgba="0.30 0.45 0.55 1"/>
      <geom name="plr_case_bottom" class="plr_object" type="box" pos="0 -0.008 0.014" size="0.102 0.092 0.014" rgba="0.30 0.45 0.55 1"/>
      <geom name="plr_case_top" class="plr_object" type="box" pos="0 0 0.16" size="0.102 0.1 0.008" rgba="0.30 0.45 0.55 1"/>
      <body name="plr_drawer" pos="0 -0.01 0.09">
        <joint name="plr_drawer_slide" type="slide" axis="0 1 0" range="-0.16 0" damping="2" armature="0.001" limited="true"
               solreflimit="0.005 1" solimplimit="0.99 0.999 0.001"/>
        <geom name="plr_drawer_front" class="plr_object" type="box" pos="0 -0.082 0.008" size="0.1 0.008 0.052" mass="0.04" rgba="0.85 0.75 0.35 1"/>
        <geom name="plr_drawer_back" class="plr_object" type="box" pos="0 0.082 0.008" size="0.1 0.008 0.052" mass="0.04" rgba="0.80 0.70 0.33 1"/>
        <geom name="plr_drawer_side_l" class="plr_object" type="box" pos="-0.092 0 0.008" size="0.008 0.074 0.052" mass="0.04" rgba="0.80 0.70 0.33 1"/>
        <geom name="plr_drawer_side_r" class="plr_object" type="box" pos="0.092 0 0.008" size="0.008 0.074 0.052" mass="0.04" rgba="0.80 0.70 0.33 1"/>
        <geom name="plr_drawer_bottom" class="plr_object" type="box" pos="0 0 -0.052" size="0.1 0.09 0.008" mass="0.04" rgba="0.80 0.70 0.33 1"/>
        <geom name="plr_handle_post_l" class="plr_object" type="capsule" fromto="-0.05 -0.15 0 -0.05 -0.09 0" size="0.009" mass="0.06" rgba="0.15 0.15 0.15 1"/>
        <geom name="plr_handle_post_r" class="plr_object" type="capsule" fromto="0.05 -0.15 0 0.05 -0.09 0" size="0.009" mass="0.06" rgba="0.15 0.15 0.15 1"/>
        <geom name="plr_handle_bar" class="plr_object" type="capsule" fromto="-0.05 -0.15 0 0.05 -0.15 0" size="0.009" mass="0.06" rgba="0.15 0.15 0.15 1"/>
      </body>
    </body>
    <site name="plr_goal" pos="0 0.54 0.09" size="0.02" rgba="0.1 0.8 0.1 1" group="3"/>
)";

}  // namespace mujoco
PLARE_END_NAMESPACE

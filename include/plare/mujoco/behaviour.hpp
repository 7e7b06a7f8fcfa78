// SPDX-License-Identifier: MIT
/// @file mujoco/behaviour.hpp
/// @brief The default behaviour mixture of the Sawyer tasks (env/behaviour.hpp), one recipe for
///        all four: a task supplies its `expert`, `reach` (approach, then hover) and a wrong-way
///        policy, and the shares that give it about half successful episodes.
///
/// Components (each with Gaussian action noise `noise`, CPL's 0.3 by default, then clipped):
/// - `expert`: the scripted expert;
/// - stopping early: the expert, holding the arm still (xyz 0, the gripper keeps its command)
///   from a step drawn in [stop_min, stop_max] on;
/// - miscalibrated: the expert seeing the object a few centimetres off (observation offsets
///   drawn per episode), so it grasps or pushes at the wrong place;
/// - `reach`: gets to the object and hovers;
/// - the wrong way (e.g. drawer-open's `lift`): the approach, then the push or pull the wrong way.
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error \
    "plare/mujoco/behaviour.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <string>
#include <vector>

#include "plare/env/behaviour.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Shares and settings of the Sawyer mixture (shares are normalised; 0 drops a component).
struct sawyer_mix {
  double expert = 0.35, stop_early = 0.15, miscalibrated = 0.15, reach = 0.2, wrong_way = 0.15;
  double noise = 0.3;
  index stop_min = 20, stop_max = 100;
  /// The miscalibration: observation `offset_dim` (Sawyer object positions are 4..6) seen off by
  /// U[offset_low, offset_high]; by default the object's height 3-8 cm too high.
  index offset_dim = 6;
  double offset_low = 0.03, offset_high = 0.08;
  std::string wrong_way_policy = "lift";
};

/// The mixture `m` describes, as components.
inline std::vector<behaviour_component> sawyer_behaviour(const sawyer_mix& m) {
  std::vector<behaviour_component> out;
  auto add = [&](std::string policy, double w) -> behaviour_component* {
    if (w <= 0) return nullptr;
    behaviour_component c;
    c.policy = std::move(policy);
    c.weight = w;
    c.noise = m.noise;
    out.push_back(std::move(c));
    return &out.back();
  };
  add("expert", m.expert);
  if (auto* c = add("expert", m.stop_early)) {
    c->stop_min = m.stop_min;
    c->stop_max = m.stop_max;
    c->stop_dims = 3;
  }
  if (auto* c = add("expert", m.miscalibrated))
    c->offsets.push_back(observation_offset{m.offset_dim, m.offset_low, m.offset_high});
  add("reach", m.reach);
  add(m.wrong_way_policy, m.wrong_way);
  return out;
}

}  // namespace mujoco
PLARE_END_NAMESPACE

// SPDX-License-Identifier: MIT
/// @file env/behaviour.hpp
/// @brief Behaviour mixtures: which scripted policies make a task's offline data, how often, and
///        how each is degraded (action noise, random actions, stopping early, a miscalibrated
///        view of the world). Tasks give a default mixture (`task_info::default_behaviour`);
///        `plare generate --mix` spells one on the command line (`parse_behaviour_mix`).
///
/// Why mixtures: data made of the expert plus zero-mean noise has the expert as its mean action,
/// so behaviour cloning recovers the expert and preference learning has nothing to show. Data
/// from several plausible behaviours (the expert, a reach-and-hover, a wrong-way push, an
/// expert that stops early or sees the object a few centimetres off) have a mean action that is
/// not the expert's, the situation CPL's noisy SAC data and a real robot's logs are in.
#pragma once

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// A miscalibration: the policy sees observation[dim] + o, with o drawn once per episode
/// uniformly from [low, high] (e.g. a Sawyer object position 4..6 a few centimetres off).
struct observation_offset {
  index dim = 0;  ///< observation component
  double low = 0, high = 0;
  friend bool operator==(const observation_offset&, const observation_offset&) = default;
};

/// One behaviour of a mixture.
struct behaviour_component {
  std::string policy = "expert";  ///< a scripted policy of the task
  double weight = 1.0;            ///< share of the episodes (weights are normalised)
  double noise = -1;              ///< std of Gaussian action noise; < 0: the mixture's
  double epsilon = -1;            ///< probability of a uniformly random action; < 0: the mixture's
  /// Stopping early: from a step drawn per episode uniformly in [stop_min, stop_max] on, the
  /// first `stop_dims` action components are zero (the arm holds still; noise still applies).
  /// stop_min < 0: never stops.
  index stop_min = -1, stop_max = -1;
  index stop_dims = 0;  ///< 0: all components (Sawyer: 3, the gripper keeps its command)
  std::vector<observation_offset> offsets;

  friend bool operator==(const behaviour_component&, const behaviour_component&) = default;

  /// The component in `--mix` syntax, e.g. `expert=0.2:noise=0.3:stop=30..90:dims=3`.
  std::string spec() const {
    std::string s = policy + "=" + fmt(weight);
    if (noise >= 0) s += ":noise=" + fmt(noise);
    if (epsilon >= 0) s += ":eps=" + fmt(epsilon);
    if (stop_min >= 0) s += ":stop=" + std::to_string(stop_min) + ".." + std::to_string(stop_max);
    if (stop_dims > 0) s += ":dims=" + std::to_string(stop_dims);
    for (const auto& o : offsets)
      s += ":obs" + std::to_string(o.dim) + "=" + fmt(o.low) + ".." + fmt(o.high);
    return s;
  }

  void validate(index action_dim = -1, index observation_dim = -1) const {
    const std::string who = "component '" + spec() + "': ";
    detail::require(std::isfinite(weight) && weight >= 0, "mix",
                    [&] { return who + "weight must be >= 0"; });
    detail::require(std::isfinite(noise), "mix", [&] { return who + "noise must be finite"; });
    detail::require(epsilon <= 1, "mix", [&] { return who + "eps must be <= 1"; });
    detail::require(stop_min < 0 || stop_max >= stop_min, "mix",
                    [&] { return who + "stop range is empty"; });
    detail::require(stop_dims >= 0 && (action_dim < 0 || stop_dims <= action_dim), "mix", [&] {
      return who + "dims must be in [0, " + std::to_string(action_dim) + "]";
    });
    for (const auto& o : offsets) {
      detail::require(o.dim >= 0 && (observation_dim < 0 || o.dim < observation_dim), "mix", [&] {
        return who + "observation index " + std::to_string(o.dim) + " is out of range";
      });
      detail::require(std::isfinite(o.low) && std::isfinite(o.high) && o.low <= o.high, "mix",
                      [&] { return who + "offset range is empty"; });
    }
  }

 private:
  static std::string fmt(double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", x);
    return b;
  }
};

namespace detail {
inline double parse_number(const std::string& text, const std::string& what) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size()) throw std::invalid_argument("trailing");
    return v;
  } catch (const std::exception&) {
    throw usage_error("--mix", what + ": '" + text + "' is not a number");
  }
}
inline std::pair<double, double> parse_range(const std::string& text, const std::string& what) {
  const auto dots = text.find("..");
  if (dots == std::string::npos) {
    const double v = parse_number(text, what);
    return {v, v};
  }
  return {parse_number(text.substr(0, dots), what), parse_number(text.substr(dots + 2), what)};
}
}  // namespace detail

/// Parses a mixture: comma-separated components `policy[=weight][:key=value]...` with keys
/// `noise`, `eps`, `stop=A..B` (steps), `dims=K` and `obsI=LO..HI` (observation offsets), e.g.
/// `expert=0.4:noise=0.3,reach=0.2,expert=0.2:stop=20..80:dims=3`.
/// @throws usage_error naming `--mix` and the bad entry.
inline std::vector<behaviour_component> parse_behaviour_mix(const std::string& text) {
  std::vector<behaviour_component> out;
  auto split = [](const std::string& s, char sep) {
    std::vector<std::string> parts;
    std::size_t b = 0;
    while (true) {
      const auto e = s.find(sep, b);
      parts.push_back(s.substr(b, e == std::string::npos ? std::string::npos : e - b));
      if (e == std::string::npos) break;
      b = e + 1;
    }
    return parts;
  };
  for (const auto& item : split(text, ',')) {
    if (item.empty()) throw usage_error("--mix", "empty entry in '" + text + "'");
    const auto fields = split(item, ':');
    behaviour_component c;
    const auto eq = fields[0].find('=');
    c.policy = fields[0].substr(0, eq);
    if (c.policy.empty()) throw usage_error("--mix", "entry '" + item + "' has no policy name");
    if (eq != std::string::npos)
      c.weight = detail::parse_number(fields[0].substr(eq + 1), "weight of '" + c.policy + "'");
    for (std::size_t k = 1; k < fields.size(); ++k) {
      const auto& f = fields[k];
      const auto e = f.find('=');
      if (e == std::string::npos)
        throw usage_error("--mix", "'" + f + "' in '" + item + "' is not key=value");
      const std::string key = f.substr(0, e), val = f.substr(e + 1),
                        what = "'" + key + "' of '" + c.policy + "'";
      if (key == "noise") {
        c.noise = detail::parse_number(val, what);
      } else if (key == "eps") {
        c.epsilon = detail::parse_number(val, what);
      } else if (key == "stop") {
        const auto [a, b] = detail::parse_range(val, what);
        if (a < 0 || a != std::floor(a) || b != std::floor(b) || b < a)
          throw usage_error("--mix",
                            what + ": '" + val + "' is not a step range A..B with 0 <= A <= B");
        c.stop_min = static_cast<index>(a);
        c.stop_max = static_cast<index>(b);
      } else if (key == "dims") {
        const double d = detail::parse_number(val, what);
        if (d < 0 || d != std::floor(d))
          throw usage_error("--mix", what + ": '" + val + "' is not a count");
        c.stop_dims = static_cast<index>(d);
      } else if (key.rfind("obs", 0) == 0 && key.size() > 3) {
        const double i = detail::parse_number(key.substr(3), "observation index in '" + key + "'");
        if (i < 0 || i != std::floor(i))
          throw usage_error("--mix", "'" + key + "' does not name an observation index");
        const auto [lo, hi] = detail::parse_range(val, what);
        c.offsets.push_back({static_cast<index>(i), lo, hi});
      } else {
        throw usage_error("--mix", "unknown key '" + key + "' in '" + item +
                                       "' (known: noise, eps, stop, dims, obsI)");
      }
    }
    c.validate();
    out.push_back(std::move(c));
  }
  return out;
}

/// The whole mixture in `--mix` syntax.
inline std::string behaviour_mix_spec(const std::vector<behaviour_component>& mix) {
  std::string s;
  for (const auto& c : mix) s += (s.empty() ? "" : ",") + c.spec();
  return s;
}

PLARE_END_NAMESPACE

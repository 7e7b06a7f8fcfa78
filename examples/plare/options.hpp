// SPDX-License-Identifier: MIT
// Option parsing helpers shared by subcommands.
#pragma once

#include <plare/core/error.hpp>
#include <string>
#include <utility>
#include <vector>

namespace plare_cli {

/// "expert=0.5,biased=0.5" -> {{"expert", 0.5}, {"biased", 0.5}}; a bare name has weight 1.
inline std::vector<std::pair<std::string, double>> parse_mix(const std::string& text) {
  std::vector<std::pair<std::string, double>> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (item.empty()) throw plare::usage_error("--mix", "empty entry in '" + text + "'");
    const auto eq = item.find('=');
    double w = 1.0;
    if (eq != std::string::npos) {
      try {
        std::size_t used = 0;
        w = std::stod(item.substr(eq + 1), &used);
        if (used != item.size() - eq - 1) throw std::invalid_argument("trailing");
      } catch (const std::exception&) {
        throw plare::usage_error("--mix", "weight '" + item.substr(eq + 1) + "' of '" + item.substr(0, eq) + "' is not a number");
      }
    }
    out.emplace_back(item.substr(0, eq), w);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

}  // namespace plare_cli

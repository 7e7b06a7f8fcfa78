// SPDX-License-Identifier: MIT
// `plare version`: the library version and the components this build has.
#include <plare/config.hpp>

#include "cli.hpp"

namespace {
plare_cli::registrar reg{{"version", "print the plare version and the components built in",
                          [](CLI::App&) {
                            return []() -> plare_cli::summary {
                              nlohmann::json components = nlohmann::json::array({"core", "io"});
#ifdef PLARE_HAS_IMAGE
                              components.push_back("image");
#endif
#ifdef PLARE_HAS_MUJOCO
                              components.push_back("mujoco");
#endif
#ifdef PLARE_HAS_HTTP
                              components.push_back("http");
#endif
                              plare_cli::say(std::string("plare ") + PLARE_VERSION_STRING + " (" +
                                             components.dump() + ")");
                              // how the numbers were built: FMA and wider vectors round differently
                              const nlohmann::json build = {
#ifdef __FMA__
                                  {"fma", true},
#else
                                  {"fma", false},
#endif
#ifdef __AVX2__
                                  {"avx2", true},
#else
                                  {"avx2", false},
#endif
#ifdef _OPENMP
                                  {"openmp", true},
#else
                                  {"openmp", false},
#endif
                              };
                              return {{"version", PLARE_VERSION_STRING}, {"components", components}, {"build", build}};
                            };
                          }}};
}  // namespace

// SPDX-License-Identifier: MIT
// `plare version`: the library version, the components this build has, and what the binary was
// built for and runs on (instruction set, CPU, OpenMP, threads, precision): a speed number is
// only meaningful with these.
#include <plare/config.hpp>

#include "cli.hpp"

namespace plare_cli {

nlohmann::json build_summary() {
  const plare::build_info b = plare::current_build();
  return {{"isa", b.isa},
          {"features", b.features},
          {"eigen_simd", b.eigen_simd},
          {"cpu", b.cpu},
          {"cpu_missing", b.cpu_missing},
          {"openmp", b.openmp},
          {"threads", b.threads},
          {"hardware_threads", b.hardware_threads},
          {"gemm", b.gemm},
          {"bf16", b.bf16},
          {"precision", "float32"},
          {"compiler", b.compiler}};
}

}  // namespace plare_cli

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::version_cmd {
plare_cli::registrar reg{
    {"version",
     "print the plare version, the components built in and what the binary was built for",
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
         const auto build = plare_cli::build_summary();
         plare_cli::say(std::string("plare ") + PLARE_VERSION_STRING + " (" + components.dump() +
                        ")");
         plare_cli::say("built for " + build["isa"].get<std::string>() + " (" +
                        build["eigen_simd"].get<std::string>() + "), OpenMP " +
                        (build["openmp"].get<bool>() ? "on" : "off") + ", " +
                        std::to_string(build["threads"].get<int>()) +
                        " training thread(s), float32, products on " +
                        build["gemm"].get<std::string>() +
                        "; --precision bf16 products: " + build["bf16"].get<std::string>());
         plare_cli::say("running on " + build["cpu"].get<std::string>() + " (" +
                        std::to_string(build["hardware_threads"].get<unsigned>()) +
                        " hardware threads)");
         if (!build["cpu_missing"].empty())
           plare_cli::say(
               "warning: this CPU lacks " + build["cpu_missing"].dump() +
               " that the binary was built for; rebuild here or with -DPLARE_NATIVE=OFF");
         return {{"version", PLARE_VERSION_STRING}, {"components", components}, {"build", build}};
       };
     }}};
}  // namespace plare_cli::version_cmd

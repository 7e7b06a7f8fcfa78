// SPDX-License-Identifier: MIT
// libFuzzer target: `plare run`'s YAML files (yaml-cpp, then plare's reading of every key):
// a configuration (CONFIG.yaml) and a sweep file (a grid over a base configuration). The input
// is a packed folder (fuzz_util.hpp): `config.yaml` is checked as `plare run config.yaml`
// checks it before any stage runs (plare_cli::check_run_config: the keys, the plan, every
// stage's options as its command checks them without its inputs); a `sweep.yaml` beside it is
// checked as `plare run --sweep` does (the grid, then each unit's configuration, which names
// its base file relative to the sweep). The program's sources are compiled into this target
// with the fuzz flags; nothing is written and nothing runs.
#include <cstdint>
#include <filesystem>
#include <string_view>

#include "cli.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto dir = plare_fuzz::scratch() / "config";
  plare_fuzz::unpack_folder(dir, std::string_view(reinterpret_cast<const char*>(data), size));
  // plare's own messages ("plare: warning: ...") are not findings: keep the output quiet
  plare_cli::options().quiet = true;
  if (std::filesystem::exists(dir / "config.yaml"))
    plare_fuzz::expect_clean_failure(
        [&] { plare_cli::check_run_config((dir / "config.yaml").string()); });
  if (std::filesystem::exists(dir / "sweep.yaml"))
    plare_fuzz::expect_clean_failure(
        [&] { plare_cli::check_run_sweep((dir / "sweep.yaml").string()); });
  return 0;
}

# The `plare` program: one executable, one source file per subcommand (examples/plare/cmd_*.cpp),
# each registering itself, so adding a subcommand touches no shared file.
find_package(CLI11 CONFIG REQUIRED)
if(NOT TARGET plare::io)
  message(STATUS "plare program skipped: it needs plare::io (nlohmann-json)")
  return()
endif()
file(GLOB PLARE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/plare/*.cpp)
# `plare run CONFIG.yaml` reads YAML through yaml-cpp (Debian: libyaml-cpp-dev, whose CMake
# package is `yaml-cpp` with the target `yaml-cpp`); without it the program is built without
# the run subcommand
find_package(yaml-cpp CONFIG QUIET)
if(TARGET yaml-cpp)
  message(STATUS "plare run: yaml-cpp ${yaml-cpp_VERSION} found")
  set(PLARE_CLI_HAS_RUN ON CACHE INTERNAL "the plare program has its run subcommand (yaml-cpp)")
else()
  message(STATUS "plare run skipped: it needs yaml-cpp (Debian: libyaml-cpp-dev)")
  set(PLARE_CLI_HAS_RUN OFF CACHE INTERNAL "the plare program has its run subcommand (yaml-cpp)")
  list(REMOVE_ITEM PLARE_CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/plare/cmd_run.cpp)
endif()
# the whole program (main.cpp too) as one object library: the program links it, and so does a
# test program that adds a teacher of its own with one registration line (tests/cli), without
# compiling any of it again; PUBLIC, so both get the same flags (plare_fast_flags: -march=native,
# OpenMP)
add_library(plare_cli_objects OBJECT ${PLARE_CLI_SOURCES})
# plare_instances: the heavy float/double instantiations compiled in their own translation unit
# (cmake/instances.cpp), beside the program's, so a clean build's two jobs share them
target_link_libraries(plare_cli_objects PUBLIC plare::core plare::io CLI11::CLI11 plare_dev_flags plare_fast_flags plare_instances)
if(TARGET yaml-cpp)
  target_link_libraries(plare_cli_objects PUBLIC yaml-cpp)
endif()
# one translation unit: every cmd_*.cpp parses CLI11, nlohmann-json, Eigen and the plare headers
# and emits the same inline code (CLI11's App and formatter, the JSON parser, Eigen's kernels);
# joined, they are parsed and emitted once
if(PLARE_UNITY_PROGRAM)
  set_target_properties(plare_cli_objects PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
endif()
# the Gemini teacher's per-task prompt files (plare label --teacher gemini)
target_compile_definitions(plare_cli_objects PRIVATE PLARE_PROMPTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/prompts")
foreach(component image mujoco http npz hdf5)
  if(TARGET plare::${component})
    target_link_libraries(plare_cli_objects PUBLIC plare::${component})
  endif()
endforeach()
add_executable(plare_cli $<TARGET_OBJECTS:plare_cli_objects>)
set_target_properties(plare_cli PROPERTIES OUTPUT_NAME plare RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(plare_cli PRIVATE plare_cli_objects)

# a PLARE run configured at compile time (plare::io::experiment; issue 16)
add_executable(point_mass_experiment ${CMAKE_CURRENT_SOURCE_DIR}/experiment/point_mass_experiment.cpp)
set_target_properties(point_mass_experiment PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(point_mass_experiment PRIVATE plare::core plare::io plare_dev_flags plare_fast_flags plare_instances)

# what the value-based oracle's scores are made of, per behaviour component (issue 14;
# examples/docs/mujoco.md, "sweep3")
if(TARGET plare::mujoco)
  add_executable(value_probe ${CMAKE_CURRENT_SOURCE_DIR}/experiments/value_probe.cpp)
  set_target_properties(value_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  target_link_libraries(value_probe PRIVATE plare::core plare::io plare::mujoco plare_dev_flags)
endif()

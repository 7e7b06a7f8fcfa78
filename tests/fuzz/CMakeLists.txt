# libFuzzer targets for every parser of outside bytes (issue 22); see README.md here. Built only
# with -DPLARE_BUILD_FUZZERS=ON and Clang (libFuzzer is Clang's: Debian's clang-14 with
# libclang-rt-14-dev), each with AddressSanitizer and UndefinedBehaviorSanitizer.
if(NOT PLARE_BUILD_FUZZERS)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PLARE_BUILD_FUZZERS needs Clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++ (Debian: clang-14, libclang-rt-14-dev)")
endif()
if(NOT TARGET plare::io)
  message(FATAL_ERROR "PLARE_BUILD_FUZZERS needs plare::io (nlohmann-json3-dev)")
endif()

set(_plare_fuzz_sanitizers -fsanitize=address,undefined -fno-sanitize-recover=undefined
                           -fno-omit-frame-pointer)
add_custom_target(plare_fuzzers)
set(PLARE_FUZZ_TARGETS "" CACHE INTERNAL "")

# plare_add_fuzzer(<name> <source> [links...]): the executable plare_fuzz_<name>
function(plare_add_fuzzer name source)
  add_executable(plare_fuzz_${name} ${source})
  target_link_libraries(plare_fuzz_${name} PRIVATE plare::core plare_dev_flags ${ARGN})
  target_compile_options(plare_fuzz_${name} PRIVATE -fsanitize=fuzzer ${_plare_fuzz_sanitizers})
  target_link_options(plare_fuzz_${name} PRIVATE -fsanitize=fuzzer ${_plare_fuzz_sanitizers})
  add_dependencies(plare_fuzzers plare_fuzz_${name})
  set(PLARE_FUZZ_TARGETS ${PLARE_FUZZ_TARGETS} ${name} CACHE INTERNAL "")
endfunction()

plare_add_fuzzer(npy fuzz_npy.cpp plare::io)
plare_add_fuzzer(manifest fuzz_manifest.cpp plare::io)
plare_add_fuzzer(label_store fuzz_label_store.cpp plare::io)
plare_add_fuzzer(checkpoint fuzz_checkpoint.cpp plare::io)
if(TARGET plare::npz)
  plare_add_fuzzer(npz fuzz_npz.cpp plare::npz)
endif()
if(TARGET plare::hdf5)
  plare_add_fuzzer(hdf5 fuzz_hdf5.cpp plare::hdf5)
endif()
if(TARGET plare::http AND TARGET plare::image)
  plare_add_fuzzer(vlm_answer fuzz_vlm_answer.cpp plare::http plare::image plare::io)
  plare_add_fuzzer(batch fuzz_batch.cpp plare::http plare::image plare::io)
endif()

# `plare run`'s YAML configurations and sweeps (examples/plare/cmd_run.cpp): the program's
# sources compiled into the target with the fuzz flags (the program is not part of this build;
# PLARE_CLI_NO_MAIN leaves out main.cpp's main, libFuzzer has the main), with every component
# the program would have
find_package(CLI11 CONFIG QUIET)
find_package(yaml-cpp CONFIG QUIET)
if(TARGET CLI11::CLI11 AND TARGET yaml-cpp)
  file(GLOB _cli_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/examples/plare/*.cpp)
  plare_add_fuzzer(config fuzz_config.cpp plare::io CLI11::CLI11 yaml-cpp
    $<TARGET_NAME_IF_EXISTS:plare::image> $<TARGET_NAME_IF_EXISTS:plare::mujoco>
    $<TARGET_NAME_IF_EXISTS:plare::http> $<TARGET_NAME_IF_EXISTS:plare::npz>
    $<TARGET_NAME_IF_EXISTS:plare::hdf5>)
  target_sources(plare_fuzz_config PRIVATE ${_cli_sources})
  target_include_directories(plare_fuzz_config PRIVATE ${PROJECT_SOURCE_DIR}/examples/plare)
  target_compile_definitions(plare_fuzz_config PRIVATE PLARE_CLI_NO_MAIN
    PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/plare/prompts")
  # one translation unit for the program's sources, as the program builds them (CMake's unity)
  set_target_properties(plare_fuzz_config PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
else()
  message(STATUS "fuzz target config skipped: it needs CLI11 and yaml-cpp")
endif()

# the seed corpora: plare's own writers (this program) and numpy / h5py (seeds.py); not part of
# plare_fuzzers (the replay reads the committed corpus; this program alone takes minutes to
# compile, it includes the trainer)
add_executable(plare_fuzz_seeds make_seeds.cpp)
target_link_libraries(plare_fuzz_seeds PRIVATE plare::core plare::io plare_dev_flags
  $<TARGET_NAME_IF_EXISTS:plare::npz> $<TARGET_NAME_IF_EXISTS:plare::hdf5>)
target_compile_definitions(plare_fuzz_seeds PRIVATE
  PLARE_FUZZ_HAS_NPZ=$<BOOL:$<TARGET_EXISTS:plare::npz>>
  PLARE_FUZZ_HAS_HDF5=$<BOOL:$<TARGET_EXISTS:plare::hdf5>>)
target_compile_options(plare_fuzz_seeds PRIVATE ${_plare_fuzz_sanitizers})
target_link_options(plare_fuzz_seeds PRIVATE ${_plare_fuzz_sanitizers})

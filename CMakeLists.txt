cmake_minimum_required(VERSION 3.25)
project(plare VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Policy learning from VLM preference feedback without reward modelling (PLARE, CPL)")

# options default to ON only when plare is the top-level project, so add_subdirectory(plare)
# adds no tests, examples or install rules to a parent.
option(PLARE_BUILD_TESTS      "Build the tests"                          ${PROJECT_IS_TOP_LEVEL})
option(PLARE_BUILD_EXAMPLES   "Build the example programs (plare CLI)"   ${PROJECT_IS_TOP_LEVEL})
option(PLARE_BUILD_BENCHMARKS "Build the Google Benchmark programs"      ${PROJECT_IS_TOP_LEVEL})
option(PLARE_INSTALL          "Add install rules"                        ${PROJECT_IS_TOP_LEVEL})
option(PLARE_WERROR           "Warnings are errors (plare's own targets only)" OFF)
option(PLARE_SANITIZE         "Build tests with ASan + UBSan"            OFF)

include(GNUInstallDirs)
include(cmake/plare_components.cmake)

if(PLARE_BUILD_TESTS OR PLARE_BUILD_EXAMPLES OR PLARE_BUILD_BENCHMARKS)
  # warnings live on a target that is never installed or exported: users' flags are theirs.
  add_library(plare_dev_flags INTERFACE)
  target_compile_options(plare_dev_flags INTERFACE
    -Wall -Wextra -Wpedantic
    $<$<CXX_COMPILER_ID:GNU>:-fconcepts-diagnostics-depth=3>
    $<$<BOOL:${PLARE_WERROR}>:-Werror>)
  if(PLARE_SANITIZE)
    target_compile_options(plare_dev_flags INTERFACE
      -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(plare_dev_flags INTERFACE -fsanitize=address,undefined)
  endif()
endif()

# examples before tests: the program's own tests need its target
if(PLARE_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(PLARE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PLARE_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(PLARE_INSTALL)
  include(cmake/plare_install.cmake)
endif()

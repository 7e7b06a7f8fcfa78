if(NOT TARGET plare::http)
  return()
endif()
plare_add_test(test_http SOURCES curl_test.cpp LINKS plare::http LABELS fast tsan)

# the Gemini teacher: golden request/response checks (no network), then the loopback fake
if(NOT TARGET plare::image OR NOT TARGET plare::io)
  return()
endif()
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
endif()
plare_add_test(test_gemini_golden SOURCES gemini_golden_test.cpp LINKS plare::http plare::image plare::io LABELS fast)
target_compile_definitions(test_gemini_golden PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
if(NOT TARGET PkgConfig::HTTPLIB)
  message(STATUS "Gemini fake-server tests skipped: cpp-httplib (libcpp-httplib-dev) not found")
  return()
endif()
# the loopback fake server (fake_gemini.hpp), compiled once for the five tests that use it: as a
# header of in-class functions, each of their translation units generated its code again
add_library(plare_fake_gemini STATIC fake_gemini.cpp)
target_link_libraries(plare_fake_gemini
  PUBLIC plare::core plare::http plare::image
  PRIVATE PkgConfig::HTTPLIB plare_dev_flags plare_fast_flags)
# the teachers over HTTP against the fake (tsan): the Gemini teacher, the OpenAI-compatible
# teacher with --stage2 conversation and --both-orders (issue 18), and Gemini's Batch API
# (--batch-api) with the store's run entries. One executable, compiled once (the three
# translation units emitted the same client, teacher and label-run code, 61 CPU-s of a clean
# build), run as three CTest tests in parallel.
plare_add_test(test_vlm_fake SOURCES gemini_fake_test.cpp openai_fake_test.cpp gemini_batch_test.cpp
  LINKS plare::http plare::image plare::io plare_fake_gemini LABELS tsan TIMEOUT 120 NO_CTEST)
target_compile_definitions(test_vlm_fake PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
plare_add_test_case(test_gemini_fake test_vlm_fake "--source-file=*gemini_fake_test.cpp")
plare_add_test_case(test_openai_fake test_vlm_fake "--source-file=*openai_fake_test.cpp")
plare_add_test_case(test_gemini_batch test_vlm_fake "--source-file=*gemini_batch_test.cpp")
# the fake as a standalone server on loopback, for running the Gemini teacher end to end in
# experiments (examples/experiments/RESULTS.md); test_gemini_cli runs it
add_executable(fake_vlm_server fake_vlm_server.cpp)
target_link_libraries(fake_vlm_server PRIVATE plare_fake_gemini plare_dev_flags plare_fast_flags)
# `plare label --teacher gemini` end to end on point-mass data, against the fake
if(TARGET plare_cli)
  plare_add_test(test_gemini_cli SOURCES gemini_cli_test.cpp LINKS plare::http plare::image plare::io plare_fake_gemini
    TIMEOUT 120)
  add_dependencies(test_gemini_cli plare_cli)
  target_compile_definitions(test_gemini_cli PRIVATE PLARE_CLI="$<TARGET_FILE:plare_cli>"
                                                   PLARE_FAKE_VLM_SERVER="$<TARGET_FILE:fake_vlm_server>")
  add_dependencies(test_gemini_cli fake_vlm_server)
endif()
if(TARGET plare::mujoco)
  # 300 drawer-open pairs through the fake with faults, and kill -9 mid-run
  add_executable(gemini_kill_driver gemini_kill_driver.cpp)
  target_link_libraries(gemini_kill_driver PRIVATE plare::core plare::io plare::http plare::image plare::mujoco plare_dev_flags plare_fast_flags)
  target_compile_definitions(gemini_kill_driver PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
  # one executable, three CTest tests run in parallel: the 300-pair run through each teacher and
  # the kill -9 test (each ~30-40 s here)
  plare_add_test(test_gemini_run SOURCES gemini_run_test.cpp
    LINKS plare::http plare::image plare::io plare::mujoco plare_fake_gemini
    LABELS mujoco TIMEOUT 240 NO_CTEST)
  add_dependencies(test_gemini_run gemini_kill_driver)
  target_compile_definitions(test_gemini_run PRIVATE
    PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts"
    PLARE_GEMINI_KILL_DRIVER="$<TARGET_FILE:gemini_kill_driver>")
  plare_add_test_case(test_gemini_run test_gemini_run "--test-case=300 drawer-open pairs*")
  plare_add_test_case(test_gemini_kill test_gemini_run "--test-case=SIGKILL mid-run*")
  plare_add_test_case(test_openai_run test_gemini_run "--test-case=the OpenAI-compatible teacher*")
endif()

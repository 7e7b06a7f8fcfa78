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
plare_add_test(test_gemini_fake SOURCES gemini_fake_test.cpp LINKS plare::http plare::image plare::io PkgConfig::HTTPLIB
  LABELS tsan TIMEOUT 120)
target_compile_definitions(test_gemini_fake PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
# the OpenAI-compatible teacher, --stage2 conversation and --both-orders (issue 18)
plare_add_test(test_openai_fake SOURCES openai_fake_test.cpp LINKS plare::http plare::image plare::io PkgConfig::HTTPLIB
  LABELS tsan TIMEOUT 120)
target_compile_definitions(test_openai_fake PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
# Gemini's Batch API (--batch-api) and the store's run entries
plare_add_test(test_gemini_batch SOURCES gemini_batch_test.cpp LINKS plare::http plare::image plare::io PkgConfig::HTTPLIB
  LABELS tsan TIMEOUT 120)
target_compile_definitions(test_gemini_batch PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
# `plare label --teacher gemini` end to end on point-mass data, against the fake
if(TARGET plare_cli)
  plare_add_test(test_gemini_cli SOURCES gemini_cli_test.cpp LINKS plare::http plare::image plare::io PkgConfig::HTTPLIB
    TIMEOUT 120)
  add_dependencies(test_gemini_cli plare_cli)
  target_compile_definitions(test_gemini_cli PRIVATE PLARE_CLI="$<TARGET_FILE:plare_cli>")
endif()
if(TARGET plare::mujoco)
  # 300 drawer-open pairs through the fake with faults, and kill -9 mid-run
  add_executable(gemini_kill_driver gemini_kill_driver.cpp)
  target_link_libraries(gemini_kill_driver PRIVATE plare::core plare::io plare::http plare::image plare::mujoco plare_dev_flags plare_fast_flags)
  target_compile_definitions(gemini_kill_driver PRIVATE PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts")
  # two executables of one file: the 300-pair run, and the kill -9 test (each ~30-40 s here)
  # and the OpenAI-compatible teacher's 300-pair run (issue 18)
  foreach(case IN ITEMS 1 2 3)
    if(case EQUAL 1)
      set(_name test_gemini_run)
    elseif(case EQUAL 2)
      set(_name test_gemini_kill)
    else()
      set(_name test_openai_run)
    endif()
    plare_add_test(${_name} SOURCES gemini_run_test.cpp
      LINKS plare::http plare::image plare::io plare::mujoco PkgConfig::HTTPLIB
      LABELS mujoco TIMEOUT 240)
    add_dependencies(${_name} gemini_kill_driver)
    target_compile_definitions(${_name} PRIVATE PLARE_GEMINI_CASE=${case}
      PLARE_PROMPTS_DIR="${PROJECT_SOURCE_DIR}/examples/prompts"
      PLARE_GEMINI_KILL_DRIVER="$<TARGET_FILE:gemini_kill_driver>")
  endforeach()
endif()

# label store, labelling runs, the asynchronous-teacher concept, the kill -9 test
if(NOT TARGET plare::io)
  message(STATUS "label tests skipped: they need plare::io")
  return()
endif()

plare_add_test(test_label_store
  SOURCES store_test.cpp async_teacher_concept_test.cpp
  LINKS plare::io
  LABELS fast tsan)

# an AsyncTeacher whose submit misses the completion: the check says what to add
plare_compile_fail(async_teacher_missing_submit async_teacher_missing_submit.cpp
  "AsyncTeacher requirement failed: add `void submit")

plare_add_test(test_label_run
  SOURCES run_test.cpp store_concurrency_test.cpp
  LINKS plare::io
  LABELS tsan
  TIMEOUT 120)

# the kill test runs this driver as a child process and SIGKILLs it
add_executable(label_kill_driver kill_driver.cpp)
target_link_libraries(label_kill_driver PRIVATE plare::core plare::io plare_dev_flags plare_fast_flags)
target_compile_definitions(label_kill_driver PRIVATE PLARE_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")
plare_add_test(test_label_kill
  SOURCES kill_test.cpp
  LINKS plare::io
  TIMEOUT 180)
add_dependencies(test_label_kill label_kill_driver)
target_compile_definitions(test_label_kill PRIVATE PLARE_LABEL_KILL_DRIVER="$<TARGET_FILE:label_kill_driver>")

# `plare label` end to end (the program is built by examples/)
if(PLARE_BUILD_EXAMPLES)
  plare_add_test(test_label_cli
    SOURCES cli_test.cpp
    LINKS plare::io
    TIMEOUT 120)
  add_dependencies(test_label_cli plare_cli)
  target_compile_definitions(test_label_cli PRIVATE PLARE_CLI="$<TARGET_FILE:plare_cli>")
endif()

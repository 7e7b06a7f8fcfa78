if(NOT TARGET plare_cli)
  return()
endif()
plare_add_test(test_cli SOURCES cli_test.cpp LINKS plare::io LABELS fast TIMEOUT 120)
plare_add_test(test_cli_train SOURCES train_report_test.cpp LINKS plare::io TIMEOUT 120)
# the durability rules of issue 15 (output refusal, lock, checksums, binding, NaN, SIGTERM, full disk)
plare_add_test(test_cli_durable SOURCES durable_cli_test.cpp LINKS plare::io TIMEOUT 180)
# kill -9 loops of train, generate and label: the `slow` tier (.ci/slow.sh), not the Release stage
plare_add_test(test_cli_kill SOURCES kill_loop_test.cpp LINKS plare::io LABELS slow TIMEOUT 600)
foreach(t test_cli test_cli_train test_cli_durable test_cli_kill)
  target_compile_definitions(${t} PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(${t} plare_cli)
endforeach()

# the program plus a teacher registered in a test file: registries and exit codes end to end
add_executable(plare_with_coin $<TARGET_OBJECTS:plare_cli_objects> coin_teacher.cpp)
target_link_libraries(plare_with_coin PRIVATE plare_cli_objects)
target_include_directories(plare_with_coin PRIVATE ${PROJECT_SOURCE_DIR}/examples/plare)
plare_add_test(test_cli_components SOURCES components_test.cpp LINKS plare::io TIMEOUT 120)
target_compile_definitions(test_cli_components PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>"
                                                       PLARE_CLI_WITH_COIN="$<TARGET_FILE:plare_with_coin>")
add_dependencies(test_cli_components plare_cli plare_with_coin)

# the same seeds give the datasets, labels, weights and success rates recorded before issue 11
plare_add_test(test_cli_regression SOURCES regression_test.cpp LINKS plare::io TIMEOUT 120)
target_compile_definitions(test_cli_regression PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
add_dependencies(test_cli_regression plare_cli)

# plare report over committed evaluation logs: the Markdown table, the gnuplot plots (decoded)
if(TARGET plare::image)
  plare_add_test(test_cli_report SOURCES report_test.cpp LINKS plare::io plare::image TIMEOUT 60)
  target_compile_definitions(test_cli_report PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_cli_report plare_cli)
endif()

# plare run CONFIG.yaml (issue 20): a tiny configuration end to end, config errors, sweeps; and
# the same run killed (SIGKILL) in each stage and resumed to the unbroken run's report (slow)
if(PLARE_CLI_HAS_RUN)
  plare_add_test(test_cli_run SOURCES run_test.cpp LINKS plare::io TIMEOUT 180)
  plare_add_test(test_cli_run_kill SOURCES run_kill_test.cpp LINKS plare::io LABELS slow TIMEOUT 600)
  foreach(t test_cli_run test_cli_run_kill)
    target_compile_definitions(${t} PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
    add_dependencies(${t} plare_cli)
  endforeach()
endif()

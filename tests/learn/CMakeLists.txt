plare_add_test(test_learn_units
  SOURCES nn_test.cpp loss_test.cpp optim_test.cpp
  LABELS fast)
plare_add_test(test_learn_train SOURCES train_test.cpp registry_test.cpp LABELS fast)
# checkpoints, the baselines (issue 19: their losses, reward model, IQL / RL-VLM-F resume and
# SFT) and the generic trainer with compile-time experiments (issue 16): one executable, compiled
# once (the three translation units emitted the same trainer, checkpoint and JSON code), run as
# three CTest tests (seconds in Release)
if(TARGET plare::io)
  plare_add_test(test_learn_io SOURCES checkpoint_test.cpp iql_test.cpp experiment_test.cpp
    LINKS plare::io LABELS fast TIMEOUT 120 NO_CTEST)
  plare_add_test_case(test_learn_checkpoint test_learn_io "--source-file=*checkpoint_test.cpp")
  plare_add_test_case(test_learn_iql test_learn_io "--source-file=*iql_test.cpp")
  plare_add_test_case(test_learn_experiment test_learn_io "--source-file=*experiment_test.cpp")
endif()
# CPL vs BC on the point-mass task: a few seconds in Release (printed, not asserted)
plare_add_test(test_learn_point_mass SOURCES learning_test.cpp TIMEOUT 300)
if(TARGET plare_cli)
  plare_add_test(test_learn_cli SOURCES cli_train_test.cpp LINKS plare::io LABELS fast TIMEOUT 120)
  target_compile_definitions(test_learn_cli PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_learn_cli plare_cli)
endif()
# built with OpenMP, as the program is: a one-tile batch ran outside any parallel region, so Eigen
# parallelised its GEMMs itself and allocated packing blocks (now core/parallel.hpp run_serial)
plare_add_test(test_learn_alloc SOURCES alloc_test.cpp LABELS fast NO_PCH)
# issue 25: batch diagnostics, held-out split, alpha auto (about a second in Release)
plare_add_test(test_learn_diag SOURCES diag_test.cpp TIMEOUT 120)
if(TARGET plare_cli)
  plare_add_test(test_learn_cli_diag SOURCES cli_diag_test.cpp LINKS plare::io TIMEOUT 180)
  target_compile_definitions(test_learn_cli_diag PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_learn_cli_diag plare_cli)
endif()
if(TARGET plare_cli)
  plare_add_test(test_learn_cli_baselines SOURCES cli_baselines_test.cpp LINKS plare::io LABELS fast TIMEOUT 120)
  target_compile_definitions(test_learn_cli_baselines PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_learn_cli_baselines plare_cli)
endif()
if(TARGET point_mass_experiment)
  # the compile-time example runs end to end (small: 300 pairs, 300 updates; 11 s of CPU, so
  # not in the sanitizer pass)
  add_test(NAME example.point_mass_experiment
           COMMAND point_mass_experiment ${CMAKE_CURRENT_BINARY_DIR}/point_mass_experiment 300 300)
  set_tests_properties(example.point_mass_experiment PROPERTIES TIMEOUT 120 ENVIRONMENT OMP_WAIT_POLICY=PASSIVE
    PASS_REGULAR_EXPRESSION "labelled 300 pairs: [0-9]+ first, [0-9]+ second, [0-9]+ equal.*success over 50 episodes after 300 updates \\(CPL after 40% BC\\): [0-9.]+%")
endif()

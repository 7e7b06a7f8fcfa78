plare_add_test(test_learn_units
  SOURCES nn_test.cpp loss_test.cpp optim_test.cpp
  LABELS fast)
plare_add_test(test_learn_train SOURCES train_test.cpp LABELS fast)
if(TARGET plare::io)
  plare_add_test(test_learn_checkpoint SOURCES checkpoint_test.cpp LINKS plare::io LABELS fast)
endif()
# CPL vs BC on the point-mass task: a few seconds in Release (the test checks < 20 s there)
plare_add_test(test_learn_point_mass SOURCES learning_test.cpp TIMEOUT 300)
if(TARGET plare_cli)
  plare_add_test(test_learn_cli SOURCES cli_train_test.cpp LINKS plare::io TIMEOUT 120)
  target_compile_definitions(test_learn_cli PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_learn_cli plare_cli)
endif()

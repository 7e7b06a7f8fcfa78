plare_add_test(test_learn_units
  SOURCES nn_test.cpp loss_test.cpp optim_test.cpp
  LABELS fast)
plare_add_test(test_learn_train SOURCES train_test.cpp LABELS fast)
plare_add_test(test_learn_point_mass SOURCES learning_test.cpp TIMEOUT 120)

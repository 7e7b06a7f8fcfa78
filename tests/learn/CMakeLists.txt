plare_add_test(test_learn_units
  SOURCES nn_test.cpp loss_test.cpp optim_test.cpp
  LABELS fast)

plare_add_test(test_core
  SOURCES rng_test.cpp dataset_test.cpp sampling_test.cpp
  LABELS fast)

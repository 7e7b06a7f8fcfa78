# The optimised training passes against plain reference maths (issue 4), built twice: without
# OpenMP (one thread, as a consumer builds by default) and with it (plare_fast_flags, 2 threads),
# so the parallel split is checked too. No timing here: speed lives in benchmarks/.
plare_add_test(test_perf_fast_path SOURCES fast_path_test.cpp LABELS fast NO_OPENMP)
if(TARGET OpenMP::OpenMP_CXX)
  plare_add_test(test_perf_fast_path_omp SOURCES fast_path_test.cpp LABELS fast)
endif()
plare_add_test(test_perf_act_alloc SOURCES act_alloc_test.cpp LABELS fast NO_PCH)

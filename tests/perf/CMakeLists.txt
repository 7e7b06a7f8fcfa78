# The optimised training passes against plain reference maths (issue 4), built twice: as users
# build by default (no OpenMP: one thread) and with OpenMP on 2 threads, so the parallel split
# is checked too. No timing here: speed lives in benchmarks/.
plare_add_test(test_perf_fast_path SOURCES fast_path_test.cpp LABELS fast)
find_package(OpenMP QUIET)
if(TARGET OpenMP::OpenMP_CXX)
  plare_add_test(test_perf_fast_path_omp SOURCES fast_path_test.cpp LINKS OpenMP::OpenMP_CXX LABELS fast)
endif()
plare_add_test(test_perf_act_alloc SOURCES act_alloc_test.cpp LABELS fast)

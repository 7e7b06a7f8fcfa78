if(NOT TARGET plare::io)
  return()
endif()
# numpy from Debian (python3-numpy) checks that what we write is what numpy reads, and back.
find_program(PLARE_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
set(_numpy "")
if(PLARE_SYSTEM_PYTHON)
  execute_process(COMMAND ${PLARE_SYSTEM_PYTHON} -c "import numpy" RESULT_VARIABLE _np OUTPUT_QUIET ERROR_QUIET)
  if(_np EQUAL 0)
    set(_numpy "PLARE_NUMPY_PYTHON=${PLARE_SYSTEM_PYTHON}")
  endif()
endif()
# npy and dataset files, and the durable-file layer (issue 15: the commit protocol through an
# injectable file-system layer: order, full disk, recovery, locks): one executable, compiled
# once, run as two CTest tests
plare_add_test(test_io SOURCES npy_test.cpp dataset_io_test.cpp durable_test.cpp LINKS plare::io
  LABELS fast ENVIRONMENT ${_numpy} NO_CTEST)
plare_add_test_case(test_io test_io "--source-file=*npy_test.cpp,*dataset_io_test.cpp")
plare_add_test_case(test_io_durable test_io "--source-file=*durable_test.cpp")
if(TARGET plare::xtensor)
  plare_add_test(test_xtensor SOURCES xtensor_test.cpp LINKS plare::xtensor LABELS fast)
endif()

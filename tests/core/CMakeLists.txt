# abi_serial.cpp without OpenMP, linked into the OpenMP-built test_core (the ABI tag, config.hpp)
add_library(test_core_serial OBJECT abi_serial.cpp)
target_link_libraries(test_core_serial PRIVATE plare::core plare_dev_flags plare_native_flags)
plare_add_test(test_core
  SOURCES rng_test.cpp dataset_test.cpp sampling_test.cpp abi_test.cpp fwd_test.cpp
  LINKS test_core_serial
  LABELS fast)

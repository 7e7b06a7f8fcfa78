cmake_minimum_required(VERSION 3.25)
project(plare_add_subdirectory_consumer LANGUAGES CXX)
add_subdirectory(${PLARE_SOURCE_DIR} plare)
add_executable(consumer ../consumer.cpp)
target_link_libraries(consumer PRIVATE plare::core plare::io)
# plare as a subproject adds no tests, examples or benchmarks to its parent
if(TARGET test_core OR TARGET plare_cli OR TARGET plare_doctest_main)
  message(FATAL_ERROR "plare added its own targets to a parent project")
endif()

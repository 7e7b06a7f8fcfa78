# The `plare` program: one executable, one source file per subcommand (examples/plare/cmd_*.cpp),
# each registering itself, so adding a subcommand touches no shared file.
find_package(CLI11 CONFIG REQUIRED)
if(NOT TARGET plare::io)
  message(STATUS "plare program skipped: it needs plare::io (nlohmann-json, xtensor)")
  return()
endif()
file(GLOB PLARE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/plare/*.cpp)
list(REMOVE_ITEM PLARE_CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/plare/main.cpp)
# everything but main as one object library: the program links it, and so does a test program
# that adds a teacher of its own with one registration line (tests/cli); PUBLIC, so both get the
# same flags (plare_fast_flags: -march=native, OpenMP)
add_library(plare_cli_objects OBJECT ${PLARE_CLI_SOURCES})
target_link_libraries(plare_cli_objects PUBLIC plare::core plare::io CLI11::CLI11 plare_dev_flags plare_fast_flags)
foreach(component image mujoco http)
  if(TARGET plare::${component})
    target_link_libraries(plare_cli_objects PUBLIC plare::${component})
  endif()
endforeach()
add_executable(plare_cli ${CMAKE_CURRENT_SOURCE_DIR}/plare/main.cpp)
set_target_properties(plare_cli PROPERTIES OUTPUT_NAME plare RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(plare_cli PRIVATE plare_cli_objects)
set(PLARE_CLI_MAIN ${CMAKE_CURRENT_SOURCE_DIR}/plare/main.cpp CACHE INTERNAL "the plare program's main()")

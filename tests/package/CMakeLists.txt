# Consumers of plare: one through the installed package (find_package), one through
# add_subdirectory. Both build and run a small program with ctest --build-and-test. The consumers
# are built without optimisation (an empty CMAKE_BUILD_TYPE): what these tests check is that they
# configure, compile, link and run, which -O3 only makes slower.

# the layout rule (README, Design; cmake/plare_components.cmake) as one file the checks read
set(_layout ${CMAKE_CURRENT_BINARY_DIR}/layout.cmake)
set(_layout_text "")
foreach(v IN ITEMS PLARE_ALL_COMPONENTS PLARE_TOP_HEADERS_core)
  string(APPEND _layout_text "set(${v} \"${${v}}\")\n")
endforeach()
foreach(c IN LISTS PLARE_ALL_COMPONENTS)
  string(APPEND _layout_text "set(PLARE_FOLDERS_${c} \"${PLARE_FOLDERS_${c}}\")\n"
                             "set(PLARE_PARTNERS_${c} \"${PLARE_PARTNERS_${c}}\")\n"
                             "set(PLARE_LIBRARY_HEADERS_${c} \"${PLARE_LIBRARY_HEADERS_${c}}\")\n")
endforeach()
file(GENERATE OUTPUT ${_layout} CONTENT "${_layout_text}")
# folders, namespaces and includes, on the source tree (a text check: a second)
add_test(NAME layout.folders
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include -DLAYOUT=${_layout}
                 -P ${PROJECT_SOURCE_DIR}/cmake/plare_check_layout.cmake)
set_tests_properties(layout.folders PROPERTIES LABELS "package;fast"
                     PASS_REGULAR_EXPRESSION "plare layout ok: ")
# the house style (.clang-format) on every C++ file: Debian's clang-format 14 (.ci installs it);
# without it the check is left out, and says so at configure time
find_program(PLARE_CLANG_FORMAT NAMES clang-format-14 clang-format)
if(PLARE_CLANG_FORMAT)
  add_test(NAME format.check
           COMMAND ${CMAKE_COMMAND} -DCLANG_FORMAT=${PLARE_CLANG_FORMAT}
                   -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/plare_check_format.cmake)
  set_tests_properties(format.check PROPERTIES LABELS "fast" PASS_REGULAR_EXPRESSION "plare format ok: ")
else()
  message(STATUS "plare: no clang-format, so no format.check test")
endif()

if(NOT TARGET plare::io)
  return()
endif()
set(_prefix ${CMAKE_CURRENT_BINARY_DIR}/prefix)
add_test(NAME package.install
         COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${_prefix})
set_tests_properties(package.install PROPERTIES FIXTURES_SETUP plare_installed LABELS package)

add_test(NAME package.find_package
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/find_package ${CMAKE_CURRENT_BINARY_DIR}/find_package
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_BUILD_TYPE=
    --test-command consumer ${CMAKE_CURRENT_BINARY_DIR}/find_package/data)
set_tests_properties(package.find_package PROPERTIES FIXTURES_REQUIRED plare_installed LABELS package
                     PASS_REGULAR_EXPRESSION "consumer ok: 3 episodes")

add_test(NAME package.add_subdirectory
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/add_subdirectory ${CMAKE_CURRENT_BINARY_DIR}/add_subdirectory
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DPLARE_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DCMAKE_BUILD_TYPE=
    --test-command consumer ${CMAKE_CURRENT_BINARY_DIR}/add_subdirectory/data)
set_tests_properties(package.add_subdirectory PROPERTIES LABELS package
                     PASS_REGULAR_EXPRESSION "consumer ok: 3 episodes")

# every header, and every umbrella header, compiles alone against its component's target (and its
# partners'), in a consumer of the installed package: the layout rule on the compiler (README,
# Design)
set(_expected)
foreach(c IN LISTS PLARE_ALL_COMPONENTS)
  set(ok TRUE)
  foreach(t IN LISTS c PLARE_PARTNERS_${c})
    if(NOT t IN_LIST PLARE_COMPONENTS)
      set(ok FALSE)
    endif()
  endforeach()
  if(NOT ok)
    continue()
  endif()
  set(n 0)
  foreach(folder IN LISTS PLARE_FOLDERS_${c})
    file(GLOB h ${PROJECT_SOURCE_DIR}/include/plare/${folder}/*.hpp)
    list(LENGTH h k)
    math(EXPR n "${n} + ${k}")
  endforeach()
  if(c STREQUAL "core")
    list(LENGTH PLARE_TOP_HEADERS_core k)
    math(EXPR n "${n} + ${k}")
  elseif(EXISTS ${PROJECT_SOURCE_DIR}/include/plare/${c}.hpp)
    math(EXPR n "${n} + 1")  # its umbrella header
  endif()
  list(APPEND _expected "${c}=${n}")
endforeach()
if(TARGET plare::http)
  list(APPEND _expected "http-alone=1")
endif()
list(JOIN _expected " " _expected_text)
add_test(NAME package.headers
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/headers ${CMAKE_CURRENT_BINARY_DIR}/headers
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_BUILD_TYPE= -DPLARE_LAYOUT=${_layout}
    --test-command headers)
# about 140 translation units at -O0, two at a time: the `slow` tier (.ci/slow.sh)
set_tests_properties(package.headers PROPERTIES FIXTURES_REQUIRED plare_installed LABELS "package;slow"
                     ENVIRONMENT CMAKE_BUILD_PARALLEL_LEVEL=2
                     PASS_REGULAR_EXPRESSION "headers ok: ${_expected_text}\n")

# examples/deploy, built against the installed package, run on a checkpoint trained here
if(TARGET plare::mujoco AND TARGET plare_cli)
  add_test(NAME package.deploy
    COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
      ${PROJECT_SOURCE_DIR}/examples/deploy ${CMAKE_CURRENT_BINARY_DIR}/deploy
      --build-generator ${CMAKE_GENERATOR}
      --build-options -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_BUILD_TYPE=
      --test-command ${CMAKE_COMMAND} -DPLARE=$<TARGET_FILE:plare_cli>
        -DDEPLOY=${CMAKE_CURRENT_BINARY_DIR}/deploy/deploy -DWORK=${CMAKE_CURRENT_BINARY_DIR}/deploy_run
        -P ${CMAKE_CURRENT_SOURCE_DIR}/deploy_run.cmake)
  # a compile of the MuJoCo headers in Release: the `slow` tier, like package.headers
  set_tests_properties(package.deploy PROPERTIES FIXTURES_REQUIRED plare_installed LABELS "package;slow"
                       PASS_REGULAR_EXPRESSION "act latency over 5 actions: p50 [0-9.]+ us, p90 [0-9.]+ us, p99 [0-9.]+ us, max [0-9.]+ us")
endif()

# Consumers of plare: one through the installed package (find_package), one through
# add_subdirectory. Both build and run a small program with ctest --build-and-test.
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
    --build-options -DCMAKE_PREFIX_PATH=${_prefix} -DCMAKE_BUILD_TYPE=Release
    --test-command consumer ${CMAKE_CURRENT_BINARY_DIR}/find_package/data)
set_tests_properties(package.find_package PROPERTIES FIXTURES_REQUIRED plare_installed LABELS package
                     PASS_REGULAR_EXPRESSION "consumer ok: 3 episodes")

add_test(NAME package.add_subdirectory
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/add_subdirectory ${CMAKE_CURRENT_BINARY_DIR}/add_subdirectory
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DPLARE_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DCMAKE_BUILD_TYPE=Release
    --test-command consumer ${CMAKE_CURRENT_BINARY_DIR}/add_subdirectory/data)
set_tests_properties(package.add_subdirectory PROPERTIES LABELS package
                     PASS_REGULAR_EXPRESSION "consumer ok: 3 episodes")

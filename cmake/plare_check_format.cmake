# The tree is in the house style of .clang-format (issue 23): clang-format --dry-run -Werror over
# every C++ file of include/, tests/, examples/, benchmarks/ and cmake/, run as `ctest -R format.check`.
# Fix with: git ls-files '*.hpp' '*.cpp' | xargs clang-format -i
# Usage: cmake -DCLANG_FORMAT=... -DSOURCE_DIR=... -P plare_check_format.cmake
cmake_minimum_required(VERSION 3.25)
set(_files)
foreach(d include tests examples benchmarks cmake)
  file(GLOB_RECURSE f ${SOURCE_DIR}/${d}/*.hpp ${SOURCE_DIR}/${d}/*.cpp)
  list(APPEND _files ${f})
endforeach()
list(LENGTH _files n)
if(n EQUAL 0)
  message(FATAL_ERROR "plare format: no C++ files under ${SOURCE_DIR}")
endif()
execute_process(COMMAND ${CLANG_FORMAT} --style=file --dry-run -Werror ${_files}
                WORKING_DIRECTORY ${SOURCE_DIR} RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  # the first problems (clang-format names the file, line and column of each)
  string(SUBSTRING "${err}" 0 4000 head)
  message(FATAL_ERROR "plare format: files differ from .clang-format's layout (fix: "
                      "clang-format -i FILE):\n${head}")
endif()
message(STATUS "plare format ok: ${n} files")

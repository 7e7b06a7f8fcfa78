# Test helpers: plare_add_test(), plare_compile_fail(), header self-containment.
find_package(doctest 2.4 CONFIG REQUIRED)

# the doctest main is compiled once, as an OBJECT library (doctest's FAQ: tests in a static
# library are silently not registered).
if(NOT TARGET plare_doctest_main)
  add_library(plare_doctest_main OBJECT ${PROJECT_SOURCE_DIR}/tests/doctest_main.cpp)
  target_link_libraries(plare_doctest_main PUBLIC doctest::doctest plare_dev_flags)
  target_compile_features(plare_doctest_main PUBLIC cxx_std_20)
endif()

# The tests' precompiled header (tests/pch.hpp: standard, Eigen, doctest and JSON headers), built
# once with the flags the tests share and reused by every test executable built with OpenMP
# (without it, _OPENMP differs and GCC would not use it). -fpch-preprocess lets ccache cache the
# compiles that use it (with CCACHE_SLOPPINESS=pch_defines,time_macros, set in .ci/lib.sh).
if(PLARE_PCH_TESTS AND NOT TARGET plare_test_pch)
  add_library(plare_test_pch OBJECT ${PROJECT_SOURCE_DIR}/tests/pch.cpp)
  target_link_libraries(plare_test_pch PUBLIC plare::core doctest::doctest plare_dev_flags plare_fast_flags)
  target_precompile_headers(plare_test_pch PRIVATE ${PROJECT_SOURCE_DIR}/tests/pch.hpp)
  target_compile_options(plare_test_pch PRIVATE -fpch-preprocess)
endif()

# plare_add_test(<name> SOURCES <files...> [LINKS <targets...>] [LABELS <labels...>]
#                [TIMEOUT <s>] [ENVIRONMENT <k=v...>] [NO_OPENMP] [NO_UNITY] [NO_CTEST] [NO_PCH])
# One executable per area; one CTest test per executable, or, with NO_CTEST, none here and one per
# plare_add_test_case() (several CTest tests running parts of one executable: compiled once, run
# in parallel). Label `fast`: the whole executable
# runs in under a second, and it is part of the sanitizer pass. Label `sanitize`: slower, but in
# the sanitizer pass too (parsers of outside bytes, whose malformed-input cases must not crash). Tests are built as the program
# is (plare_fast_flags: -march=native and OpenMP with PLARE_NATIVE), so they check the code users
# run; NO_OPENMP keeps the instruction set but builds without OpenMP (the one-thread path).
# Label `tsan`: a test of concurrent code (threads of its own: the store's writer, labelling
# runs, the HTTP client, the regret teacher), run under ThreadSanitizer by .ci/tsan.sh (target
# plare_tsan_tests).
# The sources of one test executable are compiled as one unity translation unit
# (PLARE_UNITY_TESTS, ON): each test file parses Eigen, doctest and the plare headers it needs,
# so one parse per executable instead of one per file takes minutes off a clean build. Generated
# sources (the header self-containment TUs in the build folder) stay alone, since they check
# that a header compiles by itself; NO_UNITY keeps every file apart (names that collide).
function(plare_add_test name)
  cmake_parse_arguments(T "NO_OPENMP;NO_UNITY;NO_CTEST;NO_PCH" "TIMEOUT" "SOURCES;LINKS;LABELS;ENVIRONMENT" ${ARGN})
  add_executable(${name} ${T_SOURCES} $<TARGET_OBJECTS:plare_doctest_main>)
  if(PLARE_UNITY_TESTS AND NOT T_NO_UNITY)
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
    foreach(src IN LISTS T_SOURCES)
      cmake_path(IS_PREFIX CMAKE_CURRENT_BINARY_DIR "${src}" NORMALIZE generated)
      if(generated)
        set_source_files_properties(${src} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
      endif()
    endforeach()
  endif()
  if(T_NO_OPENMP)
    set(_flags plare_native_flags)
  else()
    set(_flags plare_fast_flags plare_instances)
    # NO_PCH: a test that must define macros before Eigen is first included (alloc_counter.hpp)
    if(TARGET plare_test_pch AND NOT T_NO_PCH)
      target_precompile_headers(${name} REUSE_FROM plare_test_pch)
      # -Winvalid-pch: a header GCC refuses to use is a warning (an error with PLARE_WERROR), not a
      # silent full parse
      target_compile_options(${name} PRIVATE -fpch-preprocess -Winvalid-pch)
      foreach(src IN LISTS T_SOURCES)
        cmake_path(IS_PREFIX CMAKE_CURRENT_BINARY_DIR "${src}" NORMALIZE generated)
        if(generated)
          set_source_files_properties(${src} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
        endif()
      endforeach()
    endif()
  endif()
  target_link_libraries(${name} PRIVATE plare::core doctest::doctest plare_dev_flags ${_flags} ${T_LINKS})
  target_compile_definitions(${name} PRIVATE
    PLARE_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}/tests"
    PLARE_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  # OpenMP's idle threads sleep instead of spinning: ctest runs two tests at once on two cores,
  # and a team spinning at a barrier while its partner thread waits for a core turned
  # test_learn_iql's 5.8 s into 94.7 s (measured with two builds running; 81.0 s with libgomp's
  # default spin-then-sleep). A test that sets OMP_WAIT_POLICY itself keeps its own.
  if(NOT T_ENVIRONMENT MATCHES "OMP_WAIT_POLICY=")
    list(APPEND T_ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
  endif()
  set_target_properties(${name} PROPERTIES PLARE_TEST_TIMEOUT ${T_TIMEOUT}
    PLARE_TEST_LABELS "${T_LABELS}" PLARE_TEST_ENVIRONMENT "${T_ENVIRONMENT}")
  if(NOT T_NO_CTEST)
    plare_add_test_case(${name} ${name})
  endif()
  if("fast" IN_LIST T_LABELS OR "sanitize" IN_LIST T_LABELS)
    set_property(GLOBAL APPEND PROPERTY PLARE_FAST_TESTS ${name})
  endif()
  if("tsan" IN_LIST T_LABELS)
    set_property(GLOBAL APPEND PROPERTY PLARE_TSAN_TESTS ${name})
  endif()
endfunction()

# plare_add_test_case(<ctest name> <test executable> [doctest arguments...]): a CTest test running
# the executable of plare_add_test (with its timeout, labels and environment), e.g. with
# "--test-case=<pattern>" for one part of it.
function(plare_add_test_case name exe)
  add_test(NAME ${name} COMMAND ${exe} ${ARGN})
  get_target_property(timeout ${exe} PLARE_TEST_TIMEOUT)
  get_target_property(labels ${exe} PLARE_TEST_LABELS)
  get_target_property(environment ${exe} PLARE_TEST_ENVIRONMENT)
  # a filter that matches no test case runs nothing and exits 0: that is a failure here
  set_tests_properties(${name} PROPERTIES TIMEOUT ${timeout} LABELS "${labels}"
    ENVIRONMENT "${environment}" FAIL_REGULAR_EXPRESSION "test cases: +0 +\\|")
endfunction()

# plare_compile_fail(<name> <source> <regex> [LINKS <targets...>] [OK_LINKS <targets...>])
# Builds <source> twice: with PLARE_SHOULD_COMPILE (must succeed: the file is otherwise fine) and
# without (must fail, and the compiler output must match <regex>: the failure is the intended
# one, with the message we promise).
function(plare_compile_fail name source regex)
  cmake_parse_arguments(CF "" "" "LINKS;OK_LINKS" ${ARGN})
  foreach(kind ok ko)
    add_executable(${name}_${kind} EXCLUDE_FROM_ALL ${source})
    target_link_libraries(${name}_${kind} PRIVATE plare::core ${CF_LINKS})
    # only whether it compiles matters: no optimisation, so the check costs a parse
    target_compile_options(${name}_${kind} PRIVATE -O0)
    add_test(NAME compile_fail.${name}.${kind}
             COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${name}_${kind})
    set_tests_properties(compile_fail.${name}.${kind} PROPERTIES RESOURCE_LOCK build_tree LABELS compile)
  endforeach()
  target_compile_definitions(${name}_ok PRIVATE PLARE_SHOULD_COMPILE)
  target_link_libraries(${name}_ok PRIVATE ${CF_OK_LINKS})
  # ko: the build must fail (WILL_FAIL); message: its output must carry our sentence.
  set_tests_properties(compile_fail.${name}.ko PROPERTIES WILL_FAIL TRUE)
  add_test(NAME compile_fail.${name}.message
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${name}_ko)
  set_tests_properties(compile_fail.${name}.message PROPERTIES
    PASS_REGULAR_EXPRESSION "${regex}" RESOURCE_LOCK build_tree LABELS compile)
endfunction()

# plare_compile_fail_messages(<name> <source> MESSAGES <regex...> [FORBID <regex...>] [LINKS <targets...>])
# One source with several misuses (each behind PLARE_SHOULD_COMPILE): built with the macro it
# must compile; without it the build must fail with every one of MESSAGES in its output (one
# compile pins them all) and none of FORBID (e.g. "no matching function": the checks come first).
function(plare_compile_fail_messages name source)
  cmake_parse_arguments(CF "" "" "MESSAGES;FORBID;LINKS" ${ARGN})
  foreach(kind ok ko)
    add_executable(${name}_${kind} EXCLUDE_FROM_ALL ${source})
    target_link_libraries(${name}_${kind} PRIVATE plare::core ${CF_LINKS})
    target_compile_options(${name}_${kind} PRIVATE -O0)
  endforeach()
  target_compile_definitions(${name}_ok PRIVATE PLARE_SHOULD_COMPILE)
  add_test(NAME compile_fail.${name}.ok COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${name}_ok)
  # one -D value per list: joined with <SEP>, split again by the script
  list(JOIN CF_MESSAGES "<SEP>" messages)
  list(JOIN CF_FORBID "<SEP>" forbid)
  add_test(NAME compile_fail.${name}.messages
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DTARGET=${name}_ko "-DMESSAGES=${messages}"
                   "-DFORBID=${forbid}" -P ${PROJECT_SOURCE_DIR}/cmake/plare_check_compile_messages.cmake)
  set_tests_properties(compile_fail.${name}.ok compile_fail.${name}.messages PROPERTIES RESOURCE_LOCK build_tree LABELS compile)
endfunction()

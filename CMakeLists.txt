cmake_minimum_required(VERSION 3.25)
project(plare VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Policy learning from VLM preference feedback without reward modelling (PLARE, CPL)")

# options default to ON only when plare is the top-level project, so add_subdirectory(plare)
# adds no tests, examples or install rules to a parent.
option(PLARE_BUILD_TESTS      "Build the tests"                          ${PROJECT_IS_TOP_LEVEL})
option(PLARE_BUILD_EXAMPLES   "Build the example programs (plare CLI)"   ${PROJECT_IS_TOP_LEVEL})
option(PLARE_BUILD_BENCHMARKS "Build the Google Benchmark programs"      ${PROJECT_IS_TOP_LEVEL})
option(PLARE_INSTALL          "Add install rules"                        ${PROJECT_IS_TOP_LEVEL})
option(PLARE_WERROR           "Warnings are errors (plare's own targets only)" OFF)
option(PLARE_SANITIZE         "Build tests with ASan + UBSan"            OFF)
option(PLARE_TSAN             "Build tests with ThreadSanitizer (.ci/tsan.sh: the `tsan` tests)" OFF)
option(PLARE_BUILD_FUZZERS    "Build the libFuzzer targets (tests/fuzz; needs Clang)" OFF)
option(PLARE_UNITY_TESTS      "Compile each test executable as one translation unit" ON)
option(PLARE_PCH_TESTS        "Build the tests with a precompiled header of the third-party headers (tests/pch.hpp)" ON)
option(PLARE_UNITY_PROGRAM    "Compile the plare program as one translation unit (faster clean build; OFF for quicker edits of one subcommand)" ON)
# plare's own executables (the program, examples, tests, benchmarks) are built for the machine
# that builds them (PLARE_NATIVE) and with OpenMP when found (PLARE_OPENMP), so what users run is
# as fast as the benchmarks. Never applied to consumers of the headers. PLARE_NATIVE=OFF gives a
# portable binary (see the README's Speed).
option(PLARE_NATIVE           "Build plare's own executables with -march=native" ON)
option(PLARE_OPENMP           "Build plare's own executables with OpenMP when found" ON)

include(GNUInstallDirs)
include(cmake/plare_components.cmake)

if(PLARE_BUILD_TESTS OR PLARE_BUILD_EXAMPLES OR PLARE_BUILD_BENCHMARKS OR PLARE_BUILD_FUZZERS)
  # warnings live on a target that is never installed or exported: users' flags are theirs.
  add_library(plare_dev_flags INTERFACE)
  target_compile_options(plare_dev_flags INTERFACE
    -Wall -Wextra -Wpedantic
    $<$<CXX_COMPILER_ID:GNU>:-fconcepts-diagnostics-depth=3>
    $<$<BOOL:${PLARE_WERROR}>:-Werror>)
  if(PLARE_SANITIZE)
    target_compile_options(plare_dev_flags INTERFACE
      -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(plare_dev_flags INTERFACE -fsanitize=address,undefined)
  endif()
  if(PLARE_TSAN)
    if(PLARE_SANITIZE)
      message(FATAL_ERROR "PLARE_TSAN and PLARE_SANITIZE cannot be combined (one sanitizer runtime)")
    endif()
    target_compile_options(plare_dev_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(plare_dev_flags INTERFACE -fsanitize=thread)
  endif()
  # plare_native_flags: the instruction set; plare_fast_flags: that plus OpenMP. plare's inline
  # code is tagged with the OpenMP setting (config.hpp; tests/core/abi_test.cpp), Eigen's is not:
  # keep one setting per executable.
  add_library(plare_native_flags INTERFACE)
  add_library(plare_fast_flags INTERFACE)
  target_link_libraries(plare_fast_flags INTERFACE plare_native_flags)
  if(PLARE_NATIVE)
    target_compile_options(plare_native_flags INTERFACE -march=native
      # GCC 12's AVX-512 headers self-initialise their _mm512_undefined_* values
      # (`__m512 __Y = __Y;`), which -Wmaybe-uninitialized reports at every inlined Eigen kernel
      # under -march=native; every other warning stays an error with PLARE_WERROR.
      $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
    set(_plare_isa "-march=native")
  else()
    set(_plare_isa "portable (x86-64 baseline)")
  endif()
  set(_plare_omp "off")
  if(PLARE_OPENMP)
    find_package(OpenMP QUIET)
    if(TARGET OpenMP::OpenMP_CXX)
      target_link_libraries(plare_fast_flags INTERFACE OpenMP::OpenMP_CXX)
      set(_plare_omp "on")
    else()
      set(_plare_omp "off (not found)")
    endif()
  endif()
  # PLARE_GEMM: the products of plare's own executables (nn/gemm.hpp; the headers default to
  # Eigen, so the library stays header-only). openblas and blis mean their OpenMP builds
  # (libopenblas-openmp-dev, libblis-openmp-dev): inside plare's parallel regions they run on the
  # calling thread, a pthread build would add its own threads to ours. onednn (libdnnl-dev, also
  # OpenMP) runs the float products and needs OpenBLAS for the double ones. auto: onednn when it
  # and OpenBLAS are found, else OpenBLAS, else BLIS, else Eigen (the order of their speeds on
  # the machine measured, benchmarks/README.md "GEMM backends").
  set(PLARE_GEMM "auto" CACHE STRING "GEMM backend of plare's executables: auto, eigen, onednn, openblas or blis")
  set_property(CACHE PLARE_GEMM PROPERTY STRINGS auto eigen onednn openblas blis)
  if(NOT PLARE_GEMM MATCHES "^(auto|eigen|onednn|openblas|blis)$")
    message(FATAL_ERROR "PLARE_GEMM=${PLARE_GEMM}: expected auto, eigen, onednn, openblas or blis")
  endif()
  set(_plare_gemm "eigen")
  if(NOT PLARE_GEMM STREQUAL "eigen")
    if(NOT _plare_omp STREQUAL "on")
      if(NOT PLARE_GEMM STREQUAL "auto")
        message(FATAL_ERROR "PLARE_GEMM=${PLARE_GEMM} needs OpenMP (PLARE_OPENMP=ON and found)")
      endif()
    else()
      set(_arch_dir "${CMAKE_LIBRARY_ARCHITECTURE}")
      foreach(cand openblas blis)
        find_path(PLARE_${cand}_INCLUDE_DIR cblas.h
          PATHS /usr/include/${_arch_dir}/${cand}-openmp NO_DEFAULT_PATH)
        find_library(PLARE_${cand}_LIBRARY ${cand}
          PATHS /usr/lib/${_arch_dir}/${cand}-openmp NO_DEFAULT_PATH)
        set(_have_${cand} OFF)
        if(PLARE_${cand}_INCLUDE_DIR AND PLARE_${cand}_LIBRARY)
          set(_have_${cand} ON)
        endif()
      endforeach()
      find_path(PLARE_onednn_INCLUDE_DIR oneapi/dnnl/dnnl.h)
      find_library(PLARE_onednn_LIBRARY dnnl)
      set(_have_onednn OFF)
      if(PLARE_onednn_INCLUDE_DIR AND PLARE_onednn_LIBRARY AND _have_openblas)
        set(_have_onednn ON)
      endif()
      foreach(cand onednn openblas blis)
        if(_plare_gemm STREQUAL "eigen" AND (PLARE_GEMM STREQUAL "auto" OR PLARE_GEMM STREQUAL cand))
          if(_have_${cand})
            set(_plare_gemm ${cand})
          elseif(PLARE_GEMM STREQUAL cand)
            message(FATAL_ERROR "PLARE_GEMM=${cand}: not found (apt-get install libdnnl-dev libopenblas-openmp-dev libblis-openmp-dev: onednn needs the first two)")
          endif()
        endif()
      endforeach()
    endif()
  endif()
  if(NOT _plare_gemm STREQUAL "eigen")
    add_library(plare_gemm_backend INTERFACE)
    set(_blas ${_plare_gemm})
    if(_plare_gemm STREQUAL "onednn")
      set(_blas openblas)
      target_link_libraries(plare_gemm_backend INTERFACE ${PLARE_onednn_LIBRARY})
      target_compile_definitions(plare_gemm_backend INTERFACE PLARE_GEMM_ONEDNN)
    endif()
    target_include_directories(plare_gemm_backend SYSTEM INTERFACE ${PLARE_${_blas}_INCLUDE_DIR})
    target_link_libraries(plare_gemm_backend INTERFACE ${PLARE_${_blas}_LIBRARY})
    target_compile_definitions(plare_gemm_backend INTERFACE PLARE_GEMM_CBLAS)
    if(_blas STREQUAL "openblas")
      target_compile_definitions(plare_gemm_backend INTERFACE PLARE_GEMM_OPENBLAS)
    endif()
    target_link_libraries(plare_fast_flags INTERFACE plare_gemm_backend)
  endif()
  message(STATUS "plare executables: ${_plare_isa}, OpenMP ${_plare_omp}, GEMM ${_plare_gemm}")
  # plare_instances (cmake/instances.cpp): the explicit instantiations of the heavy float and
  # double templates, compiled once per build with the flags the program and the tests share. A
  # target that links it sees PLARE_EXTERN_TEMPLATES, so its translation units declare those
  # instantiations instead of compiling them again (the program's unity TU and each test's). A
  # target built without OpenMP must not link it: its plare code lives in another inline
  # namespace (config.hpp's ABI tag) and instantiates its own.
  add_library(plare_instances STATIC ${PROJECT_SOURCE_DIR}/cmake/instances.cpp)
  target_link_libraries(plare_instances PUBLIC plare::core plare_dev_flags plare_fast_flags)
  target_compile_definitions(plare_instances PUBLIC PLARE_EXTERN_TEMPLATES)
endif()

# examples before tests: the program's own tests need its target
if(PLARE_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(PLARE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# with the tests on, tests/CMakeLists.txt adds tests/fuzz like every other area
if(PLARE_BUILD_FUZZERS AND NOT PLARE_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()
if(PLARE_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(PLARE_INSTALL)
  include(cmake/plare_install.cmake)
endif()

# Google Benchmark programs, one per benchmarks/*.cpp (bench_<name>). Built with -O3
# -march=native and OpenMP when available: the library never forces flags on its users, the
# benchmarks show what speed costs (see benchmarks/README.md).
find_package(benchmark 1.7 CONFIG QUIET)
if(NOT TARGET benchmark::benchmark)
  message(STATUS "benchmarks skipped: Google Benchmark (libbenchmark-dev) not found")
  return()
endif()
find_package(OpenMP QUIET)
file(GLOB PLARE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS PLARE_BENCH_SOURCES)
  get_filename_component(stem ${src} NAME_WE)
  add_executable(bench_${stem} ${src})
  target_link_libraries(bench_${stem} PRIVATE plare::core benchmark::benchmark_main plare_dev_flags)
  target_compile_options(bench_${stem} PRIVATE -O3 -march=native -DNDEBUG)
  # GCC 12's AVX-512 headers self-initialise their _mm512_undefined_* values (`__m512 __Y = __Y;`),
  # which -Wmaybe-uninitialized reports at every inlined Eigen kernel under -march=native
  target_compile_options(bench_${stem} PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  if(TARGET OpenMP::OpenMP_CXX)
    target_link_libraries(bench_${stem} PRIVATE OpenMP::OpenMP_CXX)
  endif()
  foreach(component io image mujoco http)
    if(TARGET plare::${component})
      target_link_libraries(bench_${stem} PRIVATE plare::${component})
    endif()
  endforeach()
  set_target_properties(bench_${stem} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endforeach()

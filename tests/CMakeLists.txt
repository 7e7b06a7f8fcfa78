include(${PROJECT_SOURCE_DIR}/cmake/plare_testing.cmake)

# every tests/<area>/ with a CMakeLists.txt is an area; areas whose component is missing skip
# themselves (they check `TARGET plare::<component>`).
file(GLOB _areas LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _areas)
foreach(dir IN LISTS _areas)
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# the sanitizer pass builds and runs only these (`cmake --build . --target plare_fast_tests`)
get_property(_fast GLOBAL PROPERTY PLARE_FAST_TESTS)
add_custom_target(plare_fast_tests DEPENDS ${_fast})

# the ThreadSanitizer job (.ci/tsan.sh) builds and runs only these: the tests labelled `tsan`
get_property(_tsan GLOBAL PROPERTY PLARE_TSAN_TESTS)
add_custom_target(plare_tsan_tests DEPENDS ${_tsan})

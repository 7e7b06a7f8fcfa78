if(NOT TARGET plare::mujoco)
  return()
endif()
# physics checks, the expert and random bounds, replay, rendering: a few seconds in Release
set(_links plare::mujoco)
if(TARGET plare::image)
  list(APPEND _links plare::image)
endif()
# each public header compiles on its own (one generated translation unit per header)
file(GLOB _headers CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/include/plare/mujoco/*.hpp)
set(_header_tus)
foreach(h IN LISTS _headers)
  get_filename_component(stem ${h} NAME_WE)
  set(tu ${CMAKE_CURRENT_BINARY_DIR}/header_${stem}.cpp)
  file(WRITE ${tu}.in "#include <plare/mujoco/${stem}.hpp>\n")
  configure_file(${tu}.in ${tu} COPYONLY)
  list(APPEND _header_tus ${tu})
endforeach()
plare_add_test(test_mujoco
  SOURCES model_test.cpp drawer_open_test.cpp dynamics_test.cpp render_test.cpp ${_header_tus}
  LINKS ${_links}
  LABELS mujoco
  TIMEOUT 120)
# door-open and plate-slide: their own executable, so that ctest runs it beside test_mujoco
plare_add_test(test_mujoco_tasks NO_UNITY SOURCES door_open_test.cpp plate_slide_test.cpp LINKS ${_links} LABELS mujoco TIMEOUT 120)
# sweep-into (its own executable: it runs beside test_mujoco under ctest -j)
plare_add_test(test_mujoco_sweep_into SOURCES sweep_into_test.cpp LINKS ${_links} LABELS mujoco TIMEOUT 120)

# `plare generate` + `plare render` on drawer-open, as a user runs them
if(TARGET plare_cli AND TARGET plare::image AND TARGET plare::io)
  plare_add_test(test_mujoco_cli SOURCES cli_render_test.cpp sweep_into_cli_test.cpp video_cli_test.cpp LINKS plare::mujoco plare::image plare::io LABELS mujoco TIMEOUT 120)
  target_compile_definitions(test_mujoco_cli PRIVATE PLARE_CLI_PATH="$<TARGET_FILE:plare_cli>")
  add_dependencies(test_mujoco_cli plare_cli)
endif()

if(NOT TARGET plare::mujoco)
  return()
endif()
# physics checks, the expert and random bounds, replay, rendering: a few seconds in Release
set(_links plare::mujoco)
if(TARGET plare::image)
  list(APPEND _links plare::image)
endif()
plare_add_test(test_mujoco
  SOURCES model_test.cpp drawer_open_test.cpp dynamics_test.cpp render_test.cpp
  LINKS ${_links}
  LABELS mujoco
  TIMEOUT 120)

if(NOT TARGET plare::image)
  return()
endif()
plare_add_test(test_image SOURCES png_test.cpp LINKS plare::image LABELS fast)

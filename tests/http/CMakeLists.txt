if(NOT TARGET plare::http)
  return()
endif()
plare_add_test(test_http SOURCES curl_test.cpp LINKS plare::http LABELS fast)

plare_add_test(test_select SOURCES frames_test.cpp filters_test.cpp LABELS fast)

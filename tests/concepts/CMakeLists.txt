plare_add_test(test_concepts SOURCES models_test.cpp LABELS fast)

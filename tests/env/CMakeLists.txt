plare_add_test(test_env SOURCES point_mass_test.cpp generate_test.cpp LABELS fast)

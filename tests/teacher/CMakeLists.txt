plare_add_test(test_teacher SOURCES oracle_test.cpp noisy_test.cpp regret_test.cpp LABELS fast tsan)

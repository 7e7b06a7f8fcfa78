# Misuse must fail to compile with a sentence that names the concept and the missing
# requirement. Each file builds with PLARE_SHOULD_COMPILE (the otherwise-correct program) and
# without it (the misuse).
plare_compile_fail(teacher_missing_label teacher_missing_label.cpp
  "Teacher requirement failed: add `plare::teacher_result label")
plare_compile_fail(environment_missing_step environment_missing_step.cpp
  "Environment requirement failed: add `reset")
plare_compile_fail(frame_selector_untagged frame_selector_untagged.cpp
  "FrameSelector requirement failed: add `using frame_selector_concept")
# a component header without its component target: a one-line #error naming the target
if(TARGET plare::io)
  plare_compile_fail(component_without_target component_without_target.cpp
    "plare/io/\\*.hpp needs the plare::io CMake target" OK_LINKS plare::io)
endif()
# the entry points themselves (run_labelling, make_training_pairs, trainer, evaluate_policy):
# one build, every concept's sentence, and no "no matching function"
if(TARGET plare::io)
  plare_compile_fail_messages(entry_points entry_points.cpp
    MESSAGES "Teacher requirement failed: add `plare::teacher_result label"
             "PairSampler requirement failed: add `using pair_sampler_concept = plare::pair_sampler_tag"
             "FrameSelector requirement failed: add `std::vector<plare::index> select"
             "LabelFilter requirement failed: add `bool keep"
             "PreferenceLoss requirement failed: add `using preference_loss_concept = plare::preference_loss_tag"
             "Optimizer requirement failed: add `void reset"
             "Policy requirement failed: add `void act"
             "Environment requirement failed: add `reset"
    FORBID "no matching function"
    LINKS plare::io)
endif()
# issue 16: an experiment's wrong combinations, a schedule and an algorithm missing a requirement
if(TARGET plare::io)
  plare_compile_fail_messages(experiment_combinations experiment_combinations.cpp
    MESSAGES "plare::io::experiment: Loss must model PreferenceLoss"
             "plare::io::experiment: a label filter needs labels, but Teacher is plare::io::no_teacher"
             "Schedule requirement failed: add `double learning_rate"
             "Algorithm requirement failed: add `void save_state"
    LINKS plare::io)
endif()

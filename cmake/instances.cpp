// SPDX-License-Identifier: MIT
// The explicit instantiations of plare_instances (CMakeLists.txt): the float and double forms of
// the heavy templates the program, point_mass_experiment and the tests share, compiled once per
// build, while every translation unit of a target that links plare_instances sees
// PLARE_EXTERN_TEMPLATES and so only declares them. What is here:
// - mlp_policy: forward, backward and act are most of the machine code of a test that trains
//   (test_learn_units' translation unit: 42.6 user-s to compile with them, 15.8 s without);
// - the program's trainers, trainer<S> (BC, SFT, CPL) and iql_trainer<S> (IQL, RL-VLM-F): their
//   train_step and restore reach every algorithm, loss and pass, which the program's unity TU
//   and the learning tests compiled each time.
#include <plare/nn/mlp_policy.hpp>
#include <plare/train/iql.hpp>
#include <plare/train/trainer.hpp>

PLARE_BEGIN_NAMESPACE
template class mlp_policy<float>;
template class mlp_policy<double>;

template class basic_trainer<mlp_policy<float>, configured_algorithm<float, cpl_loss>, adam<float>,
                             two_phase_schedule, ignore_equal>;
template class basic_trainer<mlp_policy<double>, configured_algorithm<double, cpl_loss>,
                             adam<double>, two_phase_schedule, ignore_equal>;
template class basic_trainer<mlp_policy<float>, iql_algorithm<float>, adam<float>,
                             reward_then_cosine_schedule, soft_equal>;
template class basic_trainer<mlp_policy<double>, iql_algorithm<double>, adam<double>,
                             reward_then_cosine_schedule, soft_equal>;
PLARE_END_NAMESPACE

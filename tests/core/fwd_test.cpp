// SPDX-License-Identifier: MIT
// plare/fwd.hpp: its declarations are the definitions' (a mismatch, e.g. a default argument
// given twice or a class declared as a struct, fails to compile here, where both are seen), and
// code can name the types with it alone.
#include <doctest/doctest.h>

#include <plare/fwd.hpp>
#include <type_traits>

namespace fwd_test {
// declared with the forward declarations only: these are the signatures fwd.hpp is for
float first_reward(const plare::trajectory_dataset<float>& ds);
std::size_t policy_inputs(const plare::trainer<double>* t);
}  // namespace fwd_test

#include <plare/plare.hpp>

TEST_CASE("fwd.hpp: the forward declarations and their defaults are the definitions'") {
  static_assert(std::is_same_v<
                plare::trainer<float>,
                plare::basic_trainer<
                    plare::mlp_policy<float>, plare::configured_algorithm<float, plare::cpl_loss>,
                    plare::adam<float>, plare::two_phase_schedule, plare::ignore_equal>>);
  static_assert(
      std::is_same_v<plare::cpl_algorithm<double>, plare::cpl_algorithm<double, plare::cpl_loss>>);
  CHECK(std::is_class_v<plare::trajectory_dataset<double>>);
}

// SPDX-License-Identifier: MIT
// An environment without `step`: the check names the concept and the missing members.
#include <plare/concepts/environment.hpp>

struct my_env {
  using environment_concept = plare::environment_tag;
  plare::vector<double> obs = plare::vector<double>::Zero(1);
  plare::index observation_dim() const { return 1; }
  plare::index action_dim() const { return 1; }
  plare::index max_episode_steps() const { return 10; }
  const plare::vector<double>& reset(plare::rng&) { return obs; }
  const plare::vector<double>& observation() const { return obs; }
#ifdef PLARE_SHOULD_COMPILE
  plare::step_result step(plare::const_vector_ref<double>) { return {}; }
#endif
};

static_assert(plare::check_environment<my_env>());
int main() { return 0; }

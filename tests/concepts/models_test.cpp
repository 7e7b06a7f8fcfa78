// SPDX-License-Identifier: MIT
// Concept models and near misses: static_asserts, checked at compile time.
#include <doctest/doctest.h>

#include <plare/concepts.hpp>
#include <plare/concepts/pair_sampler.hpp>
#include <plare/core/segment.hpp>
#include <plare/env/any_environment.hpp>
#include <plare/filter/label_filters.hpp>
#include <plare/select/frames.hpp>

namespace {
using seg = plare::segment_view<float>;

struct good_teacher {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "good"; }
  plare::teacher_result label(const seg&, const seg&, plare::rng&) {
    return plare::teacher_result::success(plare::label::first());
  }
};
struct untagged_teacher {
  std::string name() const { return "untagged"; }
  plare::teacher_result label(const seg&, const seg&, plare::rng&) { return {}; }
};
struct wrong_return_teacher {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "wrong"; }
  plare::label label(const seg&, const seg&, plare::rng&) { return {}; }
};
struct no_rng_teacher {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "norng"; }
  plare::teacher_result label(const seg&, const seg&) { return {}; }
};

struct minimal_env {
  using environment_concept = plare::environment_tag;
  plare::vector<double> obs = plare::vector<double>::Zero(2);
  plare::index observation_dim() const { return 2; }
  plare::index action_dim() const { return 1; }
  plare::index max_episode_steps() const { return 3; }
  const plare::vector<double>& reset(plare::rng&) { return obs; }
  const plare::vector<double>& observation() const { return obs; }
  plare::step_result step(plare::const_vector_ref<double>) { return {}; }
};
struct env_without_step {
  using environment_concept = plare::environment_tag;
  plare::vector<double> obs;
  plare::index observation_dim() const { return 2; }
  plare::index action_dim() const { return 1; }
  plare::index max_episode_steps() const { return 3; }
  const plare::vector<double>& reset(plare::rng&) { return obs; }
  const plare::vector<double>& observation() const { return obs; }
};
struct untagged_frames {
  std::vector<plare::index> select(plare::index) const { return {0}; }
  std::string name() const { return "u"; }
};
struct frames_wrong_return {
  using frame_selector_concept = plare::frame_selector_tag;
  std::vector<int> select(plare::index) const { return {0}; }
  std::string name() const { return "w"; }
};
struct filter_without_target {
  using label_filter_concept = plare::label_filter_tag;
  bool keep(plare::label) const { return true; }
  double weight(plare::label) const { return 1; }
  std::string name() const { return "f"; }
};
struct segment_without_actions {
  using segment_concept = plare::segment_tag;
  using scalar_type = float;
  plare::index length() const { return 1; }
  Eigen::MatrixXf observations() const { return {}; }
  Eigen::MatrixXf rewards() const { return {}; }
  Eigen::MatrixXd states() const { return {}; }
};
struct int_segment {
  using segment_concept = plare::segment_tag;
  using scalar_type = int;
  plare::index length() const { return 1; }
  Eigen::MatrixXi observations() const { return {}; }
  Eigen::MatrixXi actions() const { return {}; }
  Eigen::MatrixXi rewards() const { return {}; }
  Eigen::MatrixXd states() const { return {}; }
};
struct untagged_segment {  // all members, no tag: not a Segment by accident
  using scalar_type = float;
  plare::index length() const { return 1; }
  Eigen::MatrixXf observations() const { return {}; }
  Eigen::MatrixXf actions() const { return {}; }
  Eigen::MatrixXf rewards() const { return {}; }
  Eigen::MatrixXd states() const { return {}; }
};
struct tagged_segment : untagged_segment {
  using segment_concept = plare::segment_tag;
};
struct good_sampler {
  using pair_sampler_concept = plare::pair_sampler_tag;
  std::string name() const { return "s"; }
  plare::pair_ref pair(const plare::trajectory_dataset<float>&, plare::index) const { return {}; }
};
struct untagged_sampler {
  std::string name() const { return "s"; }
  plare::pair_ref pair(const plare::trajectory_dataset<float>&, plare::index) const { return {}; }
};
struct good_loss {
  using preference_loss_concept = plare::preference_loss_tag;
  float value_and_gradient(plare::const_matrix_ref<float>, std::span<const float>,
                           std::span<const float>, plare::matrix_ref<float>) const {
    return 0;
  }
};
struct untagged_loss {
  float value_and_gradient(plare::const_matrix_ref<float>, std::span<const float>,
                           std::span<const float>, plare::matrix_ref<float>) const {
    return 0;
  }
};
struct good_optimizer {
  using optimizer_concept = plare::optimizer_tag;
  void step(std::span<float>, std::span<const float>) {}
  void reset() {}
  void set_learning_rate(double) {}
};
struct optimizer_without_reset {
  using optimizer_concept = plare::optimizer_tag;
  void step(std::span<float>, std::span<const float>) {}
  void set_learning_rate(double) {}
};
}  // namespace

static_assert(!plare::Segment<untagged_segment>);
static_assert(plare::Segment<tagged_segment> && plare::check_segment<tagged_segment>());
static_assert(plare::Segment<plare::segment_view<float>> &&
              plare::Segment<plare::segment_view<double>>);
static_assert(plare::PairSampler<good_sampler, float> &&
              plare::check_pair_sampler<good_sampler, float>());
static_assert(!plare::PairSampler<good_sampler, double>);  // pairs of float datasets only
static_assert(!plare::PairSampler<untagged_sampler, float>);
static_assert(plare::PreferenceLoss<good_loss, float> &&
              plare::check_preference_loss<good_loss, float>());
static_assert(!plare::PreferenceLoss<untagged_loss, float>);
static_assert(plare::Optimizer<good_optimizer, float> &&
              plare::check_optimizer<good_optimizer, float>());
static_assert(!plare::Optimizer<optimizer_without_reset, float>);
static_assert(plare::check_label_filter<plare::ignore_equal>());

static_assert(!plare::FrameSelector<untagged_frames>);
static_assert(!plare::FrameSelector<frames_wrong_return>);
static_assert(!plare::LabelFilter<filter_without_target>);
static_assert(!plare::Segment<segment_without_actions>);
static_assert(!plare::Segment<int_segment>);

static_assert(plare::Teacher<good_teacher, seg>);
static_assert(plare::check_teacher<good_teacher, seg>());
static_assert(!plare::Teacher<untagged_teacher, seg>);
static_assert(!plare::Teacher<wrong_return_teacher, seg>);
static_assert(!plare::Teacher<no_rng_teacher, seg>);
static_assert(!plare::ScoredTeacher<good_teacher, seg>);
static_assert(!plare::is_thread_safe_teacher<good_teacher>);

static_assert(plare::Environment<minimal_env>);
static_assert(!plare::RenderableEnvironment<minimal_env>);
static_assert(!plare::StatefulEnvironment<minimal_env>);
static_assert(!plare::Environment<env_without_step>);
static_assert(plare::Environment<plare::any_environment>);

TEST_CASE("any_environment forwards to the wrapped environment") {
  plare::any_environment e{minimal_env{}};
  plare::rng g(1);
  CHECK(e.observation_dim() == 2);
  CHECK(e.reset(g).size() == 2);
  CHECK_FALSE(e.renderable());
  CHECK_FALSE(e.stateful());
  CHECK_FALSE(e.has_full_observation());
  CHECK_THROWS_AS(e.render(8, 8), plare::error);
  CHECK(e.target<minimal_env>() != nullptr);
}
